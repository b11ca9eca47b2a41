"""The paper's learning comparison: every variant, every seed, one figure and one table.

Each (variant, seed) trains as one job of :mod:`mappohr.executors` (a local worker process, or a
Dask cluster's worker with ``cluster``; one torch thread each, every random draw seeded, so the
same seeds give the same curves) into ``OUT/<variant>-<seed>``; a finished run is reused. On a
cluster, OUT must be a folder that every worker sees at the same path (a shared file system):
the runs are written there. The figure plots, against environment ticks, each variant's training return (mean
over seeds, the band from the lowest to the highest seed), and, because returns of different
reward functions do not compare, its success rate and Total on the training episodes. The
table gives each variant's final greedy metrics on the test suite beside ``dstar``, ``rules``
and ``random``. A row is one run, so that its Added + Planning + Waiting is its Total and its
success count is that run's: for a learner, the seed of median Total (see :func:`median_run`),
named in the ``seed`` column; every seed's figures are in ``comparison.json`` beside it.
"""

from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Mapping, Sequence

import numpy as np
from tqdm import tqdm

from .control.registry import controller_spec, learned_controller
from .evaluate import Evaluation, evaluate
from .executors import Execution, run_jobs
from .files import atomic_write_text
from .learn import LEARNERS, train_algo
from .scenario import load_cases

BASELINES = ("dstar", "rules", "random")
METRICS = ("success", "added", "planning", "waiting", "total")


def _train_one(common: dict, job: tuple[str, int]) -> str:
    """Train one (variant, seed) into its run folder, or reuse a finished one; its checkpoint."""
    algo, seed = job
    run = Path(common["out"]) / f"{algo}-{seed}"
    done = run / "done.json"
    if done.exists():
        return json.loads(done.read_text())["checkpoint"]
    checkpoint = train_algo(algo, load_cases(common["cases"]), run, steps=common["steps"], seed=seed, resume=True,
                            progress_bar=common["progress"])
    atomic_write_text(done, json.dumps({"checkpoint": str(checkpoint)}))  # a crash never leaves half of it
    return str(checkpoint)


def summary(result: Evaluation, seed: int | None = None) -> dict:
    """One run's figures on the test suite: the training ``seed`` (None for a baseline), the
    number of cases, the successes and the sums of Added, Planning, Waiting and Total."""
    rows = result.rows
    return {"seed": seed, "cases": len(rows), "success": sum(r.success for r in rows),
            **{k: sum(getattr(r, k) for r in rows) for k in METRICS[1:]}}


def median_run(runs: Sequence[dict]) -> dict:
    """The run of median Total: ranked by (Total, seed), the middle one; of an even count the
    lower of the two middle ones (an average of two runs would be no run at all)."""
    if not runs:
        raise ValueError("no runs to take the median of")
    ranked = sorted(runs, key=lambda run: (run["total"], run["seed"]))
    return ranked[(len(ranked) - 1) // 2]


def comparison_table(per_seed: Mapping[str, Sequence[dict]], baselines: Mapping[str, dict], **about) -> dict:
    """The table as plain data from :func:`summary` figures: a learner's row is its
    :func:`median_run`, with every seed's figures in ``per_seed``; a baseline's row is its one
    run. ``about`` (steps, seeds, cases) is kept beside the rows."""
    rows = {algo: {**median_run(runs), "per_seed": list(runs)} for algo, runs in per_seed.items()}
    rows.update({name: {**run, "seed": None} for name, run in baselines.items()})
    return {**about, "rows": rows}


def compare(algos: Sequence[str], cases: Sequence[str], steps: int, seeds: int, out: str | os.PathLike,
            test_cases: str = "airport-test", workers: int = 2, cluster: str | None = None,
            progress: bool = False) -> dict:
    """Train, draw and tabulate; returns the table as plain data (also in ``OUT/comparison.json``).
    The trainings run on ``workers`` local processes, or on the Dask scheduler at ``cluster``;
    ``progress`` shows a bar of the trainings done and, for one worker here, each training's own."""
    unknown = [a for a in algos if a not in LEARNERS]
    if unknown:
        raise ValueError(f"unknown algorithms {unknown}: expected some of {', '.join(LEARNERS)}")
    if seeds < 1 or steps < 1 or workers < 1:
        raise ValueError("--steps, --seeds and --workers must be at least 1")
    for name in BASELINES:
        controller_spec(name)  # a renamed baseline fails here, before hours of training
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    jobs = [(algo, seed) for algo in algos for seed in range(seeds)]
    execution = Execution(workers, cluster)
    in_process = progress and workers == 1 and not cluster  # bars of other processes would interleave
    common = {"steps": steps, "cases": list(cases), "out": str(out.resolve()), "progress": in_process}
    finished = dict(tqdm(run_jobs(_train_one, jobs, execution, common), total=len(jobs), desc="trainings",
                         unit="run", disable=not progress))
    checkpoints = [finished[i] for i in range(len(jobs))]
    per_seed = {algo: [summary(evaluate(learned_controller(algo).name, test_cases, checkpoint=c), seed)
                       for (a, seed), c in zip(jobs, checkpoints) if a == algo] for algo in algos}
    baselines = {name: summary(evaluate(name, test_cases)) for name in BASELINES}
    table = comparison_table(per_seed, baselines, steps=steps, seeds=seeds, cases=list(cases), test_cases=test_cases)
    figure(algos, [out / f"{a}-{s}" for a, s in jobs], seeds, out / "comparison.png")
    atomic_write_text(out / "comparison.json", json.dumps(table, indent=1))
    atomic_write_text(out / "comparison.md", markdown(table))
    return table


def markdown(table: dict) -> str:
    """The table as Markdown: one run per row, its seed named (``-`` for a baseline)."""
    lines = ["| planner | seed | success | Added | Planning | Waiting | Total |", "|---|---|---|---|---|---|---|"]
    for name, r in table["rows"].items():
        seed = "-" if r["seed"] is None else r["seed"]
        lines.append(f"| {name} | {seed} | {r['success']}/{r['cases']} | {r['added']:.2f} | {r['planning']:.2f} | "
                     f"{r['waiting']:.0f} | {r['total']:.2f} |")
    lines += ["", "A learner's row is its seed of median Total (of an even count of seeds, the lower middle one); "
                  "a baseline's, its one run. Total = Added + Planning + Waiting, summed over the test cases."]
    return "\n".join(lines) + "\n"


def figure(algos: Sequence[str], runs: Sequence[Path], seeds: int, out: Path) -> Path:
    """Return, success rate and Total against ticks: mean over seeds and the spread."""
    import matplotlib.pyplot as plt

    from .plots import COLOURS, read_log, save_figure

    fig, axes = plt.subplots(1, 3, figsize=(16, 4.5), dpi=100)
    for k, algo in enumerate(algos):
        logs = [read_log(run) for run in runs if run.name.rsplit("-", 1)[0] == algo]
        grid = np.linspace(0, min(log["ticks"][-1] for log in logs), 60)
        for ax, key in zip(axes, ("return", "success", "total")):
            curves = np.array([np.interp(grid, log["ticks"], _filled(log[key])) for log in logs])
            colour = COLOURS[k % len(COLOURS)]
            ax.plot(grid, curves.mean(0), color=colour, label=f"{algo} ({len(logs)} seeds)")
            ax.fill_between(grid, curves.min(0), curves.max(0), color=colour, alpha=0.2)
    titles = ("training return (each variant's own reward)", "success rate on the training episodes",
              "Total (Added + Planning + Waiting) on the training episodes")
    for ax, title in zip(axes, titles):
        ax.set_title(title, fontsize=10)
        ax.set_xlabel("environment ticks")
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=8)
    return save_figure(fig, out)


def _filled(values: np.ndarray) -> np.ndarray:
    """NaN (a log row with no finished episode) replaced by the previous value."""
    values = values.copy()
    for i in range(len(values)):
        if np.isnan(values[i]):
            values[i] = values[i - 1] if i else 0.0
    return values
