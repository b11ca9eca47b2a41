"""``mappohr plan``: each agent's static guide path, as a table or JSON."""

from __future__ import annotations

import dataclasses
import json

from ..errors import InputError
from ..scenario import Scenario, load_cases, load_movingai_scen
from .command import SAFETY_DISTANCE, Command, bounded, footprint


def arguments(parser) -> None:
    """Scenarios or a MovingAI file, overrides, the planner and the output form."""
    parser.add_argument("scenarios", nargs="*", metavar="SCENARIO", help="a .toml file, a folder, or a suite name")
    parser.add_argument("--scen", metavar="FILE", help="a MovingAI .scen file (its map path relative to it)")
    parser.add_argument("--agents", type=bounded(int, 1, 100_000), default=1, metavar="N", help="with --scen: the first N tasks (default 1)")
    parser.add_argument("--footprint", metavar="NAME", help="override: aircraft, point or square-K")
    parser.add_argument("--safety-distance", type=SAFETY_DISTANCE, metavar="D", help="override: cells, 0 to 64")
    parser.add_argument("--connectivity", type=int, choices=(4, 8), help="override: 4 or 8")
    parser.add_argument("--planner", choices=("astar", "dstar"), default="astar", help="default: astar")
    parser.add_argument("--budget", type=bounded(int, 1, 10**12), metavar="N", help="node-expansion budget per agent (default: none)")
    parser.add_argument("--json", action="store_true", help="print JSON instead of a table")


def overridden(scenario: Scenario, args) -> Scenario:
    """The scenario with the footprint, safety distance and connectivity the flags override."""
    changes = {key: value for key, value in (("footprint", footprint(args.footprint)),
                                             ("safety_distance", args.safety_distance),
                                             ("connectivity", args.connectivity)) if value is not None}
    if not changes:
        return scenario
    changed = dataclasses.replace(scenario, **changes)
    if changed.problems():
        raise InputError(changed.problems())
    return changed


def run(args) -> int:
    """Every agent's guide path, as a table or JSON."""
    from ..planning.guides import guide_report

    if bool(args.scen) == bool(args.scenarios):
        raise InputError.one("mappohr plan", "", "give scenarios, or --scen FILE --agents N, not both")
    if args.scen:
        scenarios = [load_movingai_scen(args.scen, args.agents, footprint(args.footprint) or "point",
                                        args.safety_distance or 0.0, args.connectivity or 8)]
    else:
        scenarios = [overridden(s, args) for s in load_cases(args.scenarios, args.agents)]
    report = [guide_report(scenario, args.planner, args.budget) for scenario in scenarios]
    if args.json:
        print(json.dumps(report[0] if len(report) == 1 else {"cases": report}, indent=1))
        return 0
    print(f"{'case':<16} {'agent':>5} {'start':>11} {'goal':>11} {'length':>9} {'cells':>6} {'expansions':>10} {'ms':>8}")
    for case in report:
        for agent in case["agents"]:
            length = f"{agent['length']:.2f}" if agent["length"] is not None else agent["status"]
            print(f"{case['name']:<16} {agent['id']:>5} {str(tuple(agent['start'])):>11} {str(tuple(agent['goal'])):>11} "
                  f"{length:>9} {len(agent['path']):>6} {agent['expansions']:>10} {1e3 * agent['time_s']:>8.3f}")
    return 0


COMMAND = Command(
    "plan", "plan each agent's static guide path (A* or D* Lite)",
    "Plan each agent's global guide path on the static map, one agent at a time, ignoring the others: a table, "
    "or JSON with --json. Scenarios as for 'check', or a MovingAI .scen file with --scen and --agents (point "
    "agents with no safety distance unless --footprint and --safety-distance say otherwise).", arguments, run)
