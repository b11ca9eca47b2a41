"""``mappohr demo``: the D* Lite baseline against the shipped MAPPOHR policy on ``airport-test``,
like the paper's Tables 1 and 2: both tables, a summary side by side, a picture per case and an
animation of the case where the two differ most."""

from __future__ import annotations

import os
import sys
from dataclasses import dataclass
from pathlib import Path

from .evaluate import Evaluation, evaluate
from .executors import Execution, run_jobs
from .planning.astar import load_compiled_code as load_astar_code
from .planning.dstar_lite import load_compiled_code as load_dstar_code

SUITE = "airport-test"
# The two planners the demo sets side by side, with their titles.
PLANNERS = (("dstar", "D* Lite"), ("mappohr", "MAPPOHR (shipped policy)"))


@dataclass
class Demo:
    """What the demo ran and wrote."""

    out: Path
    results: dict[str, Evaluation]   # by controller name, in the order of PLANNERS
    movie: Path                      # the animation of the case where the Totals differ most

    def report(self) -> str:
        """Both tables, the summary side by side (sums over the cases) and what was written."""
        names = [name for name, _ in PLANNERS]
        lines = []
        for name, title in PLANNERS:
            lines += ["", f"{title} on {SUITE}", self.results[name].table()]
        cases = len(self.results[names[0]].rows)
        lines += ["", f"Summary (sums over the {cases} cases)", f"{'':<10} {'D* Lite':>10} {'MAPPOHR':>10}"]
        for key in ("added", "planning", "waiting", "total"):
            lines.append(f"{key.capitalize():<10} " + " ".join(
                f"{sum(getattr(r, key) for r in self.results[n].rows):>10.1f}" for n in names))
        lines.append(f"{'Success':<10} " + " ".join(
            f"{self.results[n].successes:>7}/{len(self.results[n].rows):<2}" for n in names))
        lines += ["", f"wrote {self.out / names[0]} and {self.out / names[1]}: results.csv, trajectories.json, "
                      f"plots/*.png; {self.movie}"]
        return "\n".join(lines)


def largest_gap(first: Evaluation, second: Evaluation) -> int:
    """The index of the case whose Totals differ most between two evaluations of one suite."""
    return max(range(len(first.rows)), key=lambda i: abs(first.rows[i].total - second.rows[i].total))


def run_demo(out: str | os.PathLike = "runs/demo", progress: bool = False, workers: int | None = None) -> Demo:
    """Evaluate both planners on the test suite; write their files and pictures into ``out/<name>``.
    ``workers``: processes the two planners run in side by side (default: 2 where there are two
    cores, so that each compiles its code and draws its pictures on a core of its own)."""
    from .plots import animate_case  # matplotlib: only when drawing

    out = Path(out)
    workers = min(len(PLANNERS), os.cpu_count() or 1) if workers is None else workers
    if progress and workers > 1:  # two processes' bars would write over each other: one line instead
        print(f"{' and '.join(title for _, title in PLANNERS)} on {SUITE}, side by side in {workers} processes "
              "(the first run compiles their code: about a minute) ...", file=sys.stderr, flush=True)
    jobs = [(name, out / name, progress and workers == 1) for name, _ in PLANNERS]
    finished = dict(result for _, result in run_jobs(_evaluate_and_draw, jobs, Execution(workers)))
    results = {name: finished[name] for name, _ in PLANNERS}  # in the order of PLANNERS, whichever finished first
    baseline, learned = results.values()
    case = learned.cases[largest_gap(baseline, learned)]
    folder = out / PLANNERS[1][0]
    movie = animate_case(case, folder, folder / f"{case['name']}.gif", progress=progress)
    return Demo(out, results, Path(movie))


def _evaluate_and_draw(_, job: tuple[str, Path, bool]) -> tuple[str, Evaluation]:
    """One planner on the suite: its files and a picture per case in ``folder``."""
    from .plots import plot_trajectories

    name, folder, progress = job
    if name == PLANNERS[0][0]:
        # On a fresh install both processes compile the same code: the environment, then A* and
        # D* Lite (about a minute). This one compiles the planners first while the other
        # compiles the environment; each then loads from numba's cache what the other compiled.
        load_astar_code()
        load_dstar_code()
    result = evaluate(name, SUITE, progress=progress)
    result.write(folder)
    plot_trajectories(folder / "trajectories.json", folder / "plots", progress=progress)
    return name, result
