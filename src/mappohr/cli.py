"""The ``mappohr`` command line: argument parsing and printing only.

Every sub-command calls one function of the library. Bad input prints one line per
problem on stderr and exits 2, without a traceback.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import sys

from .errors import InputError
from .geometry import Footprint
from .scenario import Scenario, builtin_suites, load_cases, load_movingai_scen

DESCRIPTION = """\
Plan the paths of several large robots (aircraft, AGVs) that move at the same time.

Scenarios are TOML files (see the README), folders of them, or built-in suites:
  {suites}
"""


def build_parser() -> argparse.ArgumentParser:
    """The argument parser with every sub-command."""
    parser = argparse.ArgumentParser(
        prog="mappohr", formatter_class=argparse.RawDescriptionHelpFormatter,
        description=DESCRIPTION.format(suites=", ".join(builtin_suites()) or "(none)"))
    commands = parser.add_subparsers(dest="command", metavar="COMMAND", required=True)

    check = commands.add_parser(
        "check", help="validate scenarios and describe them",
        description="Validate each scenario (file, folder of *.toml, or built-in suite) and describe it: "
                    "map size, free cells, footprint, where it fits, the agents. Exit 0 when all are "
                    "valid; otherwise one line per problem on stderr and exit 2.")
    check.add_argument("scenarios", nargs="+", metavar="SCENARIO", help="a .toml file, a folder, or a suite name")
    check.set_defaults(run=run_check)

    plan = commands.add_parser(
        "plan", help="plan each agent's static guide path (A* or D* Lite)",
        description="Plan each agent's global guide path on the static map, one agent at a time, ignoring "
                    "the others: a table, or JSON with --json. Scenarios as for 'check', or a MovingAI "
                    ".scen file with --scen and --agents (point agents with no safety distance unless "
                    "--footprint and --safety-distance say otherwise).")
    plan.add_argument("scenarios", nargs="*", metavar="SCENARIO", help="a .toml file, a folder, or a suite name")
    plan.add_argument("--scen", metavar="FILE", help="a MovingAI .scen file (its map path relative to it)")
    plan.add_argument("--agents", type=int, default=1, metavar="N", help="with --scen: the first N tasks (default 1)")
    plan.add_argument("--footprint", metavar="NAME", help="override: aircraft, point or square-K")
    plan.add_argument("--safety-distance", type=float, metavar="D", help="override: cells")
    plan.add_argument("--connectivity", type=int, choices=(4, 8), help="override: 4 or 8")
    plan.add_argument("--planner", choices=("astar", "dstar"), default="astar", help="default: astar")
    plan.add_argument("--budget", type=int, metavar="N", help="node-expansion budget per agent (default: none)")
    plan.add_argument("--json", action="store_true", help="print JSON instead of a table")
    plan.set_defaults(run=run_plan)

    cases = commands.add_parser("cases", help="make scenario suites").add_subparsers(
        dest="cases_command", metavar="COMMAND", required=True)
    generate = cases.add_parser(
        "generate", help="write random cases with a chosen rate of conflicting guide paths",
        description="Write COUNT scenario files to DIR in which a fraction RATE (as near as the count "
                    "allows) has guide paths that conflict when every agent follows its own one cell per "
                    "tick; starts and goals are clear of each other. The same seed gives the same files.")
    generate.add_argument("--map", required=True, metavar="MAP", help="a built-in map name or a .map file")
    generate.add_argument("--agents", type=int, default=2, metavar="N", help="agents per case (default 2)")
    generate.add_argument("--count", type=int, required=True, metavar="C", help="number of cases")
    generate.add_argument("--conflict-rate", type=float, default=0.9, metavar="R", help="default 0.9, the paper's")
    generate.add_argument("--seed", type=int, default=0, metavar="S", help="random seed (default 0)")
    generate.add_argument("--out", required=True, metavar="DIR", help="folder to write case-NN.toml files to")
    generate.add_argument("--footprint", default="aircraft", metavar="NAME", help="default: aircraft")
    generate.add_argument("--safety-distance", type=float, default=1.0, metavar="D", help="default: 1.0")
    generate.add_argument("--connectivity", type=int, choices=(4, 8), default=8, help="default: 8")
    generate.add_argument("--min-length", type=int, default=30, metavar="L", help="shortest guide path, cells (default 30)")
    generate.set_defaults(run=run_cases_generate)

    evaluate = commands.add_parser(
        "evaluate", help="run a controller over a suite: the paper's table, results.csv, trajectories.json",
        description="Run a controller on every case and print the paper's table (Case, Added, Planning, "
                    "Waiting, Total, Success, Expansions, then Total and Mean rows); write results.csv and "
                    "trajectories.json to --out. Exit 0 when it ran, whatever the successes.")
    evaluate.add_argument("--controller", required=True, metavar="NAME",
                          help="follow, dstar, rules, random; an offline solver: cbs (optimal), pp (prioritized); "
                               "or a learned one: mappohr, mappoh, mappo, ppohr, maddpg "
                               "(the shipped policy unless --checkpoint)")
    evaluate.add_argument("--cases", required=True, metavar="CASES", help="a suite name, a folder or a file")
    evaluate.add_argument("--checkpoint", metavar="FILE", help="the policy of a learned controller")
    evaluate.add_argument("--time-limit", type=float, metavar="SECONDS",
                          help="per case, for cbs and pp (default 60): past it the case counts as failed")
    evaluate.add_argument("--sample", action="store_true",
                          help="mappohr, mappoh, mappo, ppohr: draw each decision from the policy, seeded by "
                               "--seed, instead of the greedy action SPEC 8 evaluates with")
    evaluate.add_argument("--out", metavar="DIR", help="where to write the files (default runs/evaluate-NAME)")
    evaluate.add_argument("--seed", type=int, default=0, metavar="S", help="case i runs with seed S + i (default 0)")
    evaluate.set_defaults(run=run_evaluate)

    validate = commands.add_parser(
        "validate", help="re-check trajectories with exact polygon geometry",
        description="Re-check every tick of a trajectories.json with exact polygon distances (shapely), "
                    "independently of the grid code: legal moves, corners and headings, starts and goals, "
                    "bounds, distance to blocked cells and between agents, swaps. Exit 1 when a claimed "
                    "success is refuted.")
    validate.add_argument("trajectories", metavar="TRAJECTORIES", help="a trajectories.json file")
    validate.set_defaults(run=run_validate)

    train = commands.add_parser(
        "train", help="train MAPPOHR, an ablation, or MADDPG (on the CPU)",
        description="Train a learned planner: a progress bar, out/log.csv, TensorBoard scalars in "
                    "out/tensorboard, checkpoints out/checkpoint-<ticks>.pt every few updates and at the end "
                    "(Ctrl-C saves before it exits). --steps counts environment ticks. Never the test suite.")
    train.add_argument("--algo", default="mappohr", choices=("mappohr", "mappoh", "mappo", "ppohr", "maddpg"))
    train.add_argument("--cases", nargs="+", default=["airport-train"], metavar="CASES",
                       help="suites, folders or files to train on (default airport-train)")
    train.add_argument("--steps", type=int, metavar="N", help="environment ticks (default: the preset's)")
    train.add_argument("--seed", type=int, default=0, metavar="S", help="random seed (default 0)")
    train.add_argument("--out", required=True, metavar="DIR", help="run folder")
    train.add_argument("--preset", default="fast", choices=("fast", "paper"), help="default: fast")
    train.add_argument("--num-envs", type=int, metavar="K", help="environments stepped together")
    train.add_argument("--lr", type=float, metavar="LR", help="learning rate (default: the preset's)")
    train.add_argument("--anneal", action="store_true",
                       help="MAPPO: learning rate and entropy bonus fall linearly to 0 over the run")
    train.add_argument("--entropy", type=float, metavar="COEF",
                       help="MAPPO: entropy bonus coefficient (default: the preset's, 0.01)")
    train.add_argument("--resume", action="store_true", help="continue from the last checkpoint in --out")
    train.add_argument("--quiet", action="store_true", help="no progress bar")
    train.set_defaults(run=run_train)

    demo = commands.add_parser(
        "demo", help="D* Lite against the shipped MAPPOHR on airport-test, like the paper's Tables 1 and 2",
        description="Run the D* Lite baseline and the shipped MAPPOHR policy on airport-test; print both "
                    "tables and a summary side by side; write results, trajectories, a picture per case and "
                    "one animation to --out.")
    demo.add_argument("--out", default="runs/demo", metavar="DIR", help="default runs/demo")
    demo.set_defaults(run=run_demo)

    compare = commands.add_parser(
        "compare", help="the paper's learning comparison: train every variant and seed, one figure, one table",
        description="Train every algorithm for every seed in parallel worker processes (one torch thread each), "
                    "then draw training return, success rate and Total against ticks (mean over seeds and "
                    "spread) in OUT/comparison.png, and tabulate each one's final greedy metrics on the test "
                    "suite (median over seeds) beside dstar, rules and random in OUT/comparison.md. "
                    "Finished runs are reused.")
    compare.add_argument("--algos", default="mappohr,mappoh,mappo,ppohr,maddpg", metavar="A,B,...",
                         help="comma-separated (default all five)")
    compare.add_argument("--cases", nargs="+", default=["airport-train"], metavar="CASES", help="training cases")
    compare.add_argument("--steps", type=int, required=True, metavar="N", help="environment ticks per run")
    compare.add_argument("--seeds", type=int, default=3, metavar="K", help="seeds 0..K-1 (default 3)")
    compare.add_argument("--out", required=True, metavar="DIR")
    compare.add_argument("--test-cases", default="airport-test", metavar="CASES", help="default airport-test")
    compare.add_argument("--workers", type=int, default=2, metavar="W", help="parallel trainings (default 2)")
    compare.set_defaults(run=run_compare)

    plot = commands.add_parser(
        "plot", help="draw each case of a trajectories file as a PNG",
        description="A PNG per case: the map, guide paths dashed, actual paths solid, footprints at the start, "
                    "the goal, at intervals and where an agent waited, backed off or replanned (marked), the "
                    "safety zone at the closest approach; the case's metrics in the title.")
    plot.add_argument("trajectories", metavar="TRAJECTORIES")
    plot.add_argument("--out", required=True, metavar="DIR", help="folder for the PNG files")
    plot.add_argument("--case", metavar="N", help="only this case: a 0-based index or a case name")
    plot.set_defaults(run=run_plot)

    animate = commands.add_parser(
        "animate", help="animate one case of a trajectories file (GIF, or MP4 with ffmpeg)",
        description="The agents' polygons and safety zones moving one frame per tick over the map, with a "
                    "tick counter and each agent's current action.")
    animate.add_argument("trajectories", metavar="TRAJECTORIES")
    animate.add_argument("--case", required=True, metavar="N", help="a 0-based index or a case name")
    animate.add_argument("--out", required=True, metavar="FILE", help="a .gif (or .mp4) file")
    animate.add_argument("--fps", type=int, default=12, help="frames (ticks) per second (default 12)")
    animate.set_defaults(run=run_animate)

    plot_map = commands.add_parser(
        "plot-map", help="draw a map and where a footprint fits at each heading",
        description="Eight panels, one per heading: the map with the cells where the footprint fits, for "
                    "checking a new map.")
    plot_map.add_argument("map", metavar="MAP", help="a built-in map name or a .map file")
    plot_map.add_argument("--footprint", default="aircraft", metavar="NAME", help="default: aircraft")
    plot_map.add_argument("--safety-distance", type=float, default=1.0, metavar="D", help="default: 1.0")
    plot_map.add_argument("--out", metavar="FILE", help="default: MAP-NAME-FOOTPRINT.png")
    plot_map.set_defaults(run=run_plot_map)

    plot_training = commands.add_parser(
        "plot-training", help="draw return, success rate and Total curves from training runs",
        description="One figure with three panels against environment ticks: mean episode return, success "
                    "rate and Total, one line per run folder (its log.csv).")
    plot_training.add_argument("runs", nargs="+", metavar="RUN_DIR")
    plot_training.add_argument("--out", default="training.png", metavar="FILE", help="default: training.png")
    plot_training.set_defaults(run=run_plot_training)
    return parser


def run_check(args: argparse.Namespace) -> int:
    """``mappohr check``: describe the valid scenarios, report every problem of the others."""
    problems: list[str] = []
    count = 0
    for spec in args.scenarios:
        try:
            scenarios = load_cases(spec)
        except InputError as err:
            problems.extend(err.problems)
            continue
        for scenario in scenarios:
            print("\n".join(scenario.describe()))
            count += 1
    if problems:
        raise InputError(problems)
    print(f"{count} scenario{'s' if count != 1 else ''} valid")
    return 0


def _footprint(name: str | None, flag: str = "--footprint") -> Footprint | None:
    try:
        return None if name is None else Footprint.preset(name)
    except ValueError as err:
        raise InputError.one(flag, "", str(err)) from None


def _overridden(scenario: Scenario, args: argparse.Namespace) -> Scenario:
    changes = {key: value for key, value in (("footprint", _footprint(args.footprint)),
                                             ("safety_distance", args.safety_distance),
                                             ("connectivity", args.connectivity)) if value is not None}
    if not changes:
        return scenario
    changed = dataclasses.replace(scenario, **changes)
    if changed.problems():
        raise InputError(changed.problems())
    return changed


def run_plan(args: argparse.Namespace) -> int:
    """``mappohr plan``: every agent's guide path, as a table or JSON."""
    from .planning import guide_paths

    if bool(args.scen) == bool(args.scenarios):
        raise InputError.one("mappohr plan", "", "give scenarios, or --scen FILE --agents N, not both")
    if args.scen:
        if args.safety_distance is not None and args.safety_distance < 0:
            raise InputError.one("--safety-distance", "", "expected a number >= 0")
        scenarios = [load_movingai_scen(args.scen, args.agents, _footprint(args.footprint) or "point",
                                        args.safety_distance or 0.0, args.connectivity or 8)]
    else:
        scenarios = [_overridden(s, args) for s in load_cases(args.scenarios)]
    report = []
    for scenario in scenarios:
        results = guide_paths(scenario, args.planner, args.budget)
        report.append({"name": scenario.name, "agents": [
            {"id": i, "start": list(a.start), "goal": list(a.goal), "status": r.status,
             "length": r.length if r.found else None, "path": [list(c) for c in r.path],
             "expansions": r.expansions, "time_s": r.time_s}
            for i, (a, r) in enumerate(zip(scenario.agents, results))]})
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


def run_cases_generate(args: argparse.Namespace) -> int:
    """``mappohr cases generate``: write the cases and report the measured conflict rate."""
    from .cases import conflict_rate, generate_cases, write_cases
    from .maps import load_map

    scenarios = generate_cases(load_map(args.map), args.agents, args.count, args.conflict_rate, args.seed,
                               _footprint(args.footprint), args.safety_distance, args.connectivity, args.min_length)
    files = write_cases(scenarios, args.out)
    print(f"wrote {len(files)} cases to {args.out}; measured conflict rate {conflict_rate(scenarios):.2f} "
          f"(asked {args.conflict_rate:.2f})")
    return 0


def run_evaluate(args: argparse.Namespace) -> int:
    """``mappohr evaluate``: the table on stdout, the files in --out."""
    from .evaluate import evaluate

    try:
        result = evaluate(args.controller, args.cases, args.seed, args.checkpoint, progress=True,
                          time_limit=args.time_limit, sample=args.sample)
    except InputError:
        raise
    except ValueError as err:  # an unknown controller, or a checkpoint that does not fit
        raise InputError.one("--controller", "", str(err)) from None
    print(result.table())
    results, trajectories = result.write(args.out or f"runs/evaluate-{result.controller}")
    print(f"{result.successes} of {len(result.rows)} cases solved; wrote {results} and {trajectories}")
    return 0


def run_validate(args: argparse.Namespace) -> int:
    """``mappohr validate``: 1 when a claimed success is refuted."""
    from .validate import report, validate_file

    try:
        return report(validate_file(args.trajectories))
    except FileNotFoundError:
        raise InputError.one(args.trajectories, "", "no such file") from None
    except (ValueError, KeyError, TypeError) as err:
        raise InputError.one(args.trajectories, "", f"not a trajectories file: {err}") from None


def _refuse_test_suite(cases: list[str]) -> None:
    """Learners never train on the test suite (the comparison would be worthless)."""
    if "airport-test" in cases:
        raise InputError.one("--cases", "", "airport-test is the test suite: train on airport-train or generated cases")


def run_train(args: argparse.Namespace) -> int:
    """``mappohr train``."""
    from .learn import train_algo

    _refuse_test_suite(args.cases)
    cases = load_cases(args.cases)
    try:
        checkpoint = train_algo(args.algo, cases, args.out, preset=args.preset, steps=args.steps, seed=args.seed,
                                num_envs=args.num_envs, lr=args.lr, anneal=args.anneal or None, entropy=args.entropy,
                                resume=args.resume, progress_bar=not args.quiet)
    except ValueError as err:
        raise InputError.one(args.out, "", str(err)) from None
    print(f"wrote {checkpoint}")
    return 0


def run_compare(args: argparse.Namespace) -> int:
    """``mappohr compare``."""
    from .compare import compare, markdown

    _refuse_test_suite(args.cases)
    try:
        table = compare(args.algos.split(","), args.cases, args.steps, args.seeds, args.out, args.test_cases,
                        args.workers)
    except ValueError as err:
        raise InputError.one("mappohr compare", "", str(err)) from None
    print(markdown(table))
    print(f"wrote {args.out}/comparison.png, comparison.md, comparison.json")
    return 0


def run_demo(args: argparse.Namespace) -> int:
    """``mappohr demo``: the paper's comparison on the test suite."""
    from pathlib import Path

    from .evaluate import evaluate

    out = Path(args.out)
    results = {}
    for name, title in (("dstar", "D* Lite"), ("mappohr", "MAPPOHR (shipped policy)")):
        result = evaluate(name, "airport-test")
        result.write(out / name)
        print(f"\n{title} on airport-test\n{result.table()}")
        results[name] = result
    print("\nSummary (sums over the 10 cases)")
    print(f"{'':<10} {'D* Lite':>10} {'MAPPOHR':>10}")
    for key in ("added", "planning", "waiting", "total"):
        print(f"{key.capitalize():<10} " + " ".join(f"{sum(getattr(r, key) for r in results[n].rows):>10.1f}"
                                                  for n in ("dstar", "mappohr")))
    print(f"{'Success':<10} " + " ".join(f"{results[n].successes:>7}/{len(results[n].rows):<2}" for n in ("dstar", "mappohr")))
    from .plots import animate_case, plot_trajectories

    for name in results:
        plot_trajectories(out / name / "trajectories.json", out / name / "plots")
    # The case where the two planners differ most, animated for MAPPOHR.
    gap = max(range(len(results["dstar"].rows)),
              key=lambda i: abs(results["dstar"].rows[i].total - results["mappohr"].rows[i].total))
    movie = animate_case(results["mappohr"].cases[gap], out / "mappohr", out / "mappohr" / f"{results['mappohr'].cases[gap]['name']}.gif")
    print(f"\nwrote {out / 'dstar'} and {out / 'mappohr'}: results.csv, trajectories.json, plots/*.png; {movie}")
    return 0


def _trajectories_problem(path: str, err: Exception) -> InputError:
    if isinstance(err, FileNotFoundError):
        return InputError.one(path, "", "no such file")
    return InputError.one(path, "", str(err) if isinstance(err, ValueError) else f"not a trajectories file: {err}")


def run_plot(args: argparse.Namespace) -> int:
    """``mappohr plot``."""
    from .plots import plot_trajectories

    try:
        files = plot_trajectories(args.trajectories, args.out, args.case)
    except (OSError, ValueError, KeyError) as err:
        raise _trajectories_problem(args.trajectories, err) from None
    print("\n".join(str(f) for f in files))
    return 0


def run_animate(args: argparse.Namespace) -> int:
    """``mappohr animate``."""
    from .plots import animate_case, load_trajectories, pick_case

    try:
        cases, base = load_trajectories(args.trajectories)
        print(animate_case(pick_case(cases, args.case), base, args.out, fps=args.fps))
    except (OSError, ValueError, KeyError) as err:
        raise _trajectories_problem(args.trajectories, err) from None
    return 0


def run_plot_map(args: argparse.Namespace) -> int:
    """``mappohr plot-map``."""
    from .maps import load_map
    from .plots import plot_map

    grid = load_map(args.map)
    footprint = _footprint(args.footprint)
    out = args.out or f"{grid.name}-{footprint.name}.png"
    print(plot_map(grid, footprint, args.safety_distance, out))
    return 0


def run_plot_training(args: argparse.Namespace) -> int:
    """``mappohr plot-training``."""
    from .plots import plot_training

    try:
        print(plot_training(args.runs, args.out))
    except (OSError, ValueError, KeyError) as err:
        raise InputError.one(args.runs[0], "log.csv", f"cannot read the training log: {err}") from None
    return 0


def main(argv: list[str] | None = None) -> int:
    """Entry point of the ``mappohr`` console script."""
    args = build_parser().parse_args(argv)
    try:
        return args.run(args)
    except InputError as err:
        for line in err.problems:
            print(line, file=sys.stderr)
        return 2
    except KeyboardInterrupt as err:
        print(f"interrupted{': ' + str(err) if str(err) else ''}", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
