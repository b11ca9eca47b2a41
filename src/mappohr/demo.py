"""``mappohr demo``: the D* Lite baseline against the shipped MAPPOHR policy on ``airport-test``,
like the paper's Tables 1 and 2: both tables, a summary side by side, a picture per case and an
animation of the case where the two differ most."""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path

from .evaluate import Evaluation, evaluate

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


def run_demo(out: str | os.PathLike = "runs/demo", progress: bool = False) -> Demo:
    """Evaluate both planners on the test suite; write their files and pictures into ``out/<name>``."""
    from .plots import animate_case, plot_trajectories  # matplotlib: only when drawing

    out = Path(out)
    results = {}
    for name, _ in PLANNERS:
        results[name] = evaluate(name, SUITE, progress=progress)
        results[name].write(out / name)
        plot_trajectories(out / name / "trajectories.json", out / name / "plots", progress=progress)
    baseline, learned = (results[name] for name, _ in PLANNERS)
    case = learned.cases[largest_gap(baseline, learned)]
    folder = out / PLANNERS[1][0]
    movie = animate_case(case, folder, folder / f"{case['name']}.gif", progress=progress)
    return Demo(out, results, Path(movie))
