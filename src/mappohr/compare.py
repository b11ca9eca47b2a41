"""The paper's learning comparison: every variant, every seed, one figure and one table.

Each (variant, seed) trains in a worker process (one torch thread each, every random draw
seeded, so the same seeds give the same curves) into ``OUT/<variant>-<seed>``; a finished run
is reused. The figure plots, against environment ticks, each variant's training return (mean
over seeds, the band from the lowest to the highest seed), and, because returns of different
reward functions do not compare, its success rate and Total on the training episodes. The
table gives each variant's final greedy metrics on the test suite, the median over seeds,
beside ``dstar``, ``rules`` and ``random``.
"""

from __future__ import annotations

import json
import os
import statistics
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path
from typing import Sequence

import numpy as np

from .evaluate import evaluate
from .learn import ALGORITHMS, train_algo
from .files import atomic_write_text
from .scenario import load_cases

BASELINES = ("dstar", "rules", "random")
METRICS = ("success", "added", "planning", "waiting", "total")


def _train_one(algo: str, seed: int, steps: int, cases: list[str], out: str) -> str:
    run = Path(out)
    done = run / "done.json"
    if done.exists():
        return json.loads(done.read_text())["checkpoint"]
    checkpoint = train_algo(algo, load_cases(cases), run, steps=steps, seed=seed, resume=True, progress_bar=False)
    done.write_text(json.dumps({"checkpoint": str(checkpoint)}))
    return str(checkpoint)


def _summary(result) -> dict:
    rows = result.rows
    return {"success": sum(r.success for r in rows), **{k: sum(getattr(r, k) for r in rows) for k in METRICS[1:]}}


def compare(algos: Sequence[str], cases: Sequence[str], steps: int, seeds: int, out: str | os.PathLike,
            test_cases: str = "airport-test", workers: int = 2) -> dict:
    """Train, draw and tabulate; returns the table as plain data (also in ``OUT/comparison.json``)."""
    unknown = [a for a in algos if a not in ALGORITHMS]
    if unknown:
        raise ValueError(f"unknown algorithms {unknown}: expected some of {', '.join(ALGORITHMS)}")
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    jobs = [(algo, seed) for algo in algos for seed in range(seeds)]
    with ProcessPoolExecutor(max_workers=workers) as pool:
        checkpoints = list(pool.map(_train_one, [a for a, _ in jobs], [s for _, s in jobs], [steps] * len(jobs),
                                    [list(cases)] * len(jobs), [str(out / f"{a}-{s}") for a, s in jobs]))
    table = {"steps": steps, "seeds": seeds, "cases": list(cases), "test_cases": test_cases, "rows": {}}
    for algo in algos:
        per_seed = [_summary(evaluate(algo, test_cases, checkpoint=c))
                    for (a, _), c in zip(jobs, checkpoints) if a == algo]
        table["rows"][algo] = {k: statistics.median(r[k] for r in per_seed) for k in METRICS}
        table["rows"][algo]["per_seed"] = per_seed
    for name in BASELINES:
        table["rows"][name] = _summary(evaluate(name, test_cases))
    figure(algos, [out / f"{a}-{s}" for a, s in jobs], seeds, out / "comparison.png")
    atomic_write_text(out / "comparison.json", json.dumps(table, indent=1))
    atomic_write_text(out / "comparison.md", markdown(table))
    return table


def markdown(table: dict) -> str:
    """The table as Markdown (medians over seeds for the learners)."""
    lines = [f"| planner | success | Added | Planning | Waiting | Total |", "|---|---|---|---|---|---|"]
    for name, r in table["rows"].items():
        lines.append(f"| {name} | {r['success']:g}/10 | {r['added']:.1f} | {r['planning']:.2f} | {r['waiting']:.0f} | "
                     f"{r['total']:.1f} |")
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
