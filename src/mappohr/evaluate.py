"""Run a controller over a suite: the paper's table, ``results.csv``, ``agents.csv`` and ``trajectories.json``.

The files follow docs/model.md#file-formats and are replaced together. Every episode is seeded: case i runs
with seed ``seed + i``, so the same seed gives the same results.
"""

from __future__ import annotations

import csv
import io
import json
import math
import os
import time
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from typing import Callable, Sequence

import numpy as np
from tqdm import tqdm

from .control import Controller, make_controller
from .env import make_env
from .env.world import World
from .files import replace_together
from .maps import BUILTIN_MAPS
from .metrics import COLUMNS as METRIC_COLUMNS
from .metrics import CaseMetrics, agent_costs, case_metrics
from .planning.problem import Status
from .scenario import Scenario, load_cases


PACKAGE = "package:"  # a reference to a file of the package's data folder, wherever it is installed
#: results.csv: the metrics, then what else an analysis of many runs needs.
COLUMNS = METRIC_COLUMNS + ("n_agents", "seed", "reason", "solve_s")
AGENT_COLUMNS = ("case", "agent", "start_x", "start_y", "goal_x", "goal_y", "arrival_tick", "added", "waiting",
                 "reason")
#: Why an episode ended (the first that applies): an offline solver's failure, every agent at
#: its goal, a collision, a decision cap used up, the tick limit, or no agent able to go on.
# Why an agent's episode ended, the first of these that holds: an offline solver's failure (a
# Status), then what happened to it in the episode.
REASONS = (str(Status.TIMEOUT), str(Status.INFEASIBLE), "goal", "collision", "decision_cap", "tick_limit", "stuck")


@dataclass
class Evaluation:
    """Per-case metrics, facts and trajectories of one controller on one suite; ``facts[i]``
    holds case i's ``n_agents``, ``seed``, ``reason``, ``solve_s`` and its agents' rows."""

    controller: str
    rows: list[CaseMetrics]
    cases: list[dict]
    facts: list[dict] = field(default_factory=list)

    def table(self) -> str:
        """The paper's table: each case, then Total and Mean rows."""
        head = f"{'Case':<12} {'Added':>9} {'Planning':>9} {'Waiting':>9} {'Total':>9} {'Success':>8} {'Expansions':>11}"
        lines = [head, "-" * len(head)]
        for r in self.rows:
            lines.append(f"{r.case:<12} {r.added:>9.2f} {r.planning:>9.2f} {r.waiting:>9.1f} {r.total:>9.2f} "
                         f"{r.success:>8d} {r.expansions:>11d}")
        n = max(len(self.rows), 1)
        sums = {k: sum(getattr(r, k) for r in self.rows) for k in ("added", "planning", "waiting", "total", "success", "expansions")}
        lines.append("-" * len(head))
        lines.append(f"{'Total':<12} {sums['added']:>9.2f} {sums['planning']:>9.2f} {sums['waiting']:>9.1f} "
                     f"{sums['total']:>9.2f} {sums['success'] / n:>8.2f} {sums['expansions']:>11d}")
        lines.append(f"{'Mean':<12} {sums['added'] / n:>9.2f} {sums['planning'] / n:>9.2f} {sums['waiting'] / n:>9.1f} "
                     f"{sums['total'] / n:>9.2f} {'-':>8} {sums['expansions'] / n:>11.0f}")
        return "\n".join(lines)

    @property
    def successes(self) -> int:
        """Number of successful cases."""
        return sum(r.success for r in self.rows)

    def write(self, out: str | os.PathLike) -> tuple[Path, Path]:
        """Write ``results.csv``, ``agents.csv`` and ``trajectories.json`` into ``out``, together: a
        crash leaves the old set or the new one (:func:`mappohr.files.replace_together`). Returns
        the paths of results.csv and trajectories.json."""
        results = [{**r.row(), **{k: f[k] for k in COLUMNS[len(METRIC_COLUMNS):]}} for r, f in zip(self.rows, self.facts)]
        agents = [row for f in self.facts for row in f["agents"]]
        cases = [portable(case, Path(out)) for case in self.cases]
        trajectories = json.dumps({"controller": self.controller, "cases": cases})
        written = replace_together(out, {"results.csv": csv_text(COLUMNS, results),
                                         "agents.csv": csv_text(AGENT_COLUMNS, agents),
                                         "trajectories.json": trajectories})
        return written[0], written[2]


def portable(case: dict, folder: Path) -> dict:
    """A trajectories record whose map and scenario references survive moving the run folder: a
    built-in map by its name, a package file as ``package:<path in the package's data>``, any
    other file by its path relative to ``folder`` (where the record is written)."""
    data = Path(str(resources.files("mappohr") / "data")).resolve()

    def reference(path: str | None, builtin_name: bool) -> str | None:
        if path is None:
            return None
        path = Path(path).resolve()
        if path.is_relative_to(data):
            inside = path.relative_to(data)
            if builtin_name and inside.parent == Path("maps") and inside.stem in BUILTIN_MAPS:
                return inside.stem
            return f"{PACKAGE}{inside.as_posix()}"
        return os.path.relpath(path, folder.resolve())

    return {**case, "map": reference(case["map"], True), "scenario": reference(case.get("scenario"), False)}


def csv_text(columns: Sequence[str], rows: Sequence[dict]) -> str:
    """Rows as CSV text: floats to 6 decimals, NaN and None as empty cells."""
    buffer = io.StringIO()
    writer = csv.DictWriter(buffer, fieldnames=columns, lineterminator="\n")
    writer.writeheader()
    for row in rows:
        writer.writerow({k: cell_text(row[k]) for k in columns})
    return buffer.getvalue()


def cell_text(value) -> str:
    """A value as the CSV files hold it: floats to 6 decimals, NaN and None as empty."""
    if value is None or (isinstance(value, float) and math.isnan(value)):
        return ""
    if isinstance(value, (float, np.floating)):
        return repr(round(float(value), 6))
    return str(value)


def run_episode(env, controller: Controller, case: int, seed: int, tick_seconds: list[float] | None = None,
                watch: Callable[[object, dict, dict], None] | None = None) -> World:
    """One episode of ``controller`` on case ``case``; returns the finished world. ``tick_seconds``,
    when given, gets each tick's thinking time for every agent at once: the wall time of
    ``controller.act`` plus the tick's Replans, which the environment runs for a guided
    controller (``reset``, where an offline solver plans, is not a tick). ``watch(env,
    observations, actions)``, when given, sees each tick's actions before they are played."""
    observations, infos = env.reset(seed=seed, options={"case": case})
    controller.reset(env, seed)
    clock = time.perf_counter
    while env.agents:
        started = clock()
        actions = controller.act(env, observations, infos)
        chose, planned = clock() - started, env.world.replan_seconds
        if watch is not None:
            watch(env, observations, actions)
        observations, _, _, _, infos = env.step(actions)
        if tick_seconds is not None:
            tick_seconds.append(chose + env.world.replan_seconds - planned)
    return env.world


@dataclass
class Episode:
    """One case played by one controller: the world at the end, its metrics, its trajectories
    record, the offline solver's solution (None for an online controller) and the seconds of
    every tick's decisions."""

    world: World
    metrics: CaseMetrics
    record: dict
    solution: object | None = None
    tick_seconds: list[float] = field(default_factory=list)
    facts: dict = field(default_factory=dict)


def run_case(controller: Controller, scenario: Scenario, seed: int) -> Episode:
    """Play ``scenario`` with ``controller`` in a fresh environment under its settings, seeded by
    ``seed``: what :func:`evaluate` and the benchmark do for each case."""
    if controller.settings is None:
        raise ValueError(f"controller {controller.name!r} has no settings: build it with make_controller, "
                         "or register it (mappohr.control.register)")
    env = make_env([scenario], **controller.settings)
    ticks: list[float] = []
    world = run_episode(env, controller, 0, seed, ticks)
    solution = controller.solution
    metrics = case_metrics(world, controller.name, solution and (solution.seconds, solution.expansions))
    record = trajectory(world, metrics)
    if solution is not None:
        record["solver"] = {"status": str(solution.status), "seconds": solution.seconds, "nodes": solution.nodes,
                            "expansions": solution.expansions, "stopped_by": solution.stopped_by}
    if controller.report:
        record["planner"] = dict(controller.report)
    return Episode(world, metrics, record, solution, ticks, episode_facts(world, solution))


def episode_facts(world: World, solution) -> dict:
    """What results.csv (but the run's seed) and agents.csv say of an episode beside its metrics."""
    reasons = [agent_reason(world, i, solution) for i in range(len(world.agents))]
    failed = [r for r in reasons if r != "goal"]
    reason = min(failed, key=REASONS.index) if failed else "goal"
    agents = [{"case": world.scenario.name, "agent": i, "start_x": spec.start[0], "start_y": spec.start[1],
               "goal_x": spec.goal[0], "goal_y": spec.goal[1], "arrival_tick": record.arrival_tick,
               "added": added, "waiting": waiting, "reason": why}
              for i, (spec, record, (added, waiting), why)
              in enumerate(zip(world.scenario.agents, world.records, agent_costs(world), reasons))]
    return {"n_agents": len(world.agents), "reason": reason,
            "solve_s": solution.seconds if solution is not None else math.nan, "agents": agents}


def agent_reason(world: World, i: int, solution=None) -> str:
    """Why agent i's episode ended (:data:`REASONS`): an offline solver's failure (its agents
    then wait out the tick limit), its goal, a collision, its decision cap, the tick limit, or
    stuck (the episode ended, every agent arrived, collided or capped, before it got there)."""
    agent = world.agents[i]
    if solution is not None and solution.status != Status.SOLVED:
        return str(solution.status)
    if agent.collided:
        return "collision"
    if agent.arrived:
        return "goal"
    if agent.capped:
        return "decision_cap"
    return "tick_limit" if world.tick >= world.data.tick_limit else "stuck"


def trajectory(world: World, metrics: CaseMetrics) -> dict:
    """One case of ``trajectories.json`` (docs/model.md#file-formats)."""
    scenario = world.scenario
    return {
        "name": scenario.name,
        "map": str(scenario.map.path) if scenario.map.path else None,
        "scenario": str(scenario.source) if scenario.source else None,
        "connectivity": scenario.connectivity,
        "safety_distance": scenario.safety_distance,
        "mode": world.settings.mode,
        "tick_limit": world.data.tick_limit,
        "success": bool(metrics.success),
        "metrics": {k: v for k, v in metrics.row().items() if k not in ("case", "controller")},
        "agents": [{
            "id": i,
            "polygon": [list(v) for v in footprint.vertices],
            "turns": footprint.turns,
            "safety_distance": d,
            "start": list(spec.start),
            "goal": list(spec.goal),
            "guide_path": [list(c) for c in world.data.guides[i]],
            "guides": [{"tick": tick, "path": cells.tolist()} for tick, cells in world.guide_log[i]],
            "states": record.states,
            "actions": record.actions,
            "reached_goal": agent.arrived,
            "collided": agent.collided,
            "stopped": agent.stop_reason or ("tick limit" if world.tick >= world.data.tick_limit else None),
            "arrival_tick": record.arrival_tick,
            "stopped_tick": int(world.stop_tick[i]) if world.stop_tick[i] >= 0 else None,
            "replans": record.replans,
            "replan_budget_hits": record.budget_hits,
        } for i, (spec, (footprint, d), agent, record) in enumerate(zip(
            scenario.agents, map(scenario.kind_spec, scenario.agents), world.agents, world.records))],
    }


def evaluate(controller: str | Controller, cases: str | os.PathLike | Sequence[Scenario], seed: int = 0,
             checkpoint: str | None = None, progress: bool = False, time_limit: float | None = None,
             sample: bool = False) -> Evaluation:
    """Run ``controller`` on every case; a fresh environment per case, under its settings.
    ``time_limit``: seconds per case for an offline solver (``cbs``, ``pp``); ``sample``: a
    learned controller draws its actions from the policy (seeded) instead of the greedy ones."""
    if isinstance(controller, str):
        controller = make_controller(controller, checkpoint, time_limit, sample)
    scenarios = load_cases(cases) if isinstance(cases, (str, os.PathLike)) else list(cases)
    with tqdm(scenarios, desc=controller.name, disable=not progress, leave=False) as bar:  # closed on errors too
        episodes = [run_case(controller, scenario, seed + i) for i, scenario in enumerate(bar)]
    return Evaluation(controller.name, [e.metrics for e in episodes], [e.record for e in episodes],
                      [{**e.facts, "seed": seed} for e in episodes])  # the run's seed: case i ran with seed + i
