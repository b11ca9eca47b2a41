"""Run a controller over a suite: the paper's table, ``results.csv`` and ``trajectories.json``.

Both files follow docs/model.md#file-formats and are written atomically. Every episode is seeded: case i runs
with seed ``seed + i``, so the same seed gives the same results.
"""

from __future__ import annotations

import csv
import io
import json
import os
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Sequence

from tqdm import tqdm

from .control import Controller, make_controller
from .env import make_env
from .env.world import World
from .files import replace_together
from .metrics import COLUMNS, CaseMetrics, case_metrics
from .scenario import Scenario, load_cases


@dataclass
class Evaluation:
    """Per-case metrics and trajectories of one controller on one suite."""

    controller: str
    rows: list[CaseMetrics]
    cases: list[dict]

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
        """Write ``results.csv`` and ``trajectories.json`` into ``out``, together: a crash leaves
        the old pair or the new one (:func:`mappohr.files.replace_together`)."""
        buffer = io.StringIO()
        writer = csv.DictWriter(buffer, fieldnames=COLUMNS, lineterminator="\n")
        writer.writeheader()
        for r in self.rows:
            writer.writerow({k: (round(v, 6) if isinstance(v, float) else v) for k, v in r.row().items()})
        trajectories = json.dumps({"controller": self.controller, "cases": self.cases})
        results, trajectories = replace_together(out, {"results.csv": buffer.getvalue(),
                                                       "trajectories.json": trajectories})
        return results, trajectories


def run_episode(env, controller: Controller, case: int, seed: int, tick_seconds: list[float] | None = None) -> World:
    """One episode of ``controller`` on case ``case``; returns the finished world. ``tick_seconds``,
    when given, gets the wall time of each tick's ``controller.act`` (every agent's action at once;
    ``reset``, where an offline solver plans, is not a tick)."""
    observations, infos = env.reset(seed=seed, options={"case": case})
    controller.reset(env, seed)
    clock = time.perf_counter
    while env.agents:
        started = clock()
        actions = controller.act(env, observations, infos)
        if tick_seconds is not None:
            tick_seconds.append(clock() - started)
        observations, _, _, _, infos = env.step(actions)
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


def run_case(controller: Controller, scenario: Scenario, seed: int) -> Episode:
    """Play ``scenario`` with ``controller`` in a fresh environment under its settings, seeded by
    ``seed``: what :func:`evaluate` and the benchmark do for each case."""
    env = make_env([scenario], **controller.settings)
    ticks: list[float] = []
    world = run_episode(env, controller, 0, seed, ticks)
    solution = getattr(controller, "solution", None)  # offline solvers
    metrics = case_metrics(world, controller.name, solution and (solution.seconds, solution.expansions))
    record = trajectory(world, metrics)
    if solution is not None:
        record["solver"] = {"status": solution.status, "seconds": solution.seconds, "nodes": solution.nodes,
                            "expansions": solution.expansions}
    return Episode(world, metrics, record, solution, ticks)


def trajectory(world: World, metrics: CaseMetrics) -> dict:
    """One case of ``trajectories.json`` (docs/model.md#file-formats)."""
    scenario = world.scenario
    footprint = scenario.footprint
    return {
        "name": scenario.name,
        "map": str(scenario.map.path) if scenario.map.path else None,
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
            "start": list(spec.start),
            "goal": list(spec.goal),
            "guide_path": [list(c) for c in world.data.guides[i]],
            "states": record.states,
            "actions": record.actions,
            "reached_goal": agent.arrived,
            "collided": agent.collided,
            "stopped": agent.stop_reason or ("tick limit" if world.tick >= world.data.tick_limit else None),
            "arrival_tick": record.arrival_tick,
            "replans": record.replans,
            "replan_budget_hits": record.budget_hits,
        } for i, (spec, agent, record) in enumerate(zip(scenario.agents, world.agents, world.records))],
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
    rows, records = [], []
    for i, scenario in enumerate(tqdm(scenarios, desc=controller.name, disable=not progress, leave=False)):
        episode = run_case(controller, scenario, seed + i)
        rows.append(episode.metrics)
        records.append(episode.record)
    return Evaluation(controller.name, rows, records)
