"""Compare two controllers with mappohr's Python API: a table side by side, pictures, a chart.

By default the D* Lite baseline (``dstar``: every aircraft follows its guide path and replans
around the others when it sees a risk) and prioritized planning (``pp``: the agents' timed
paths planned one after another before the first tick) play the four-aircraft scenario
beside this script::

    python examples/compare_controllers.py                      # writes ./runs/compare-controllers
    python examples/compare_controllers.py --controllers dstar,rhcr --cases airport-test --out runs/cmp

Into ``--out`` it writes, for each controller, its evaluation (``results.csv``, ``agents.csv``,
``trajectories.json``, as ``mappohr evaluate`` does) and a picture of every case
(``plots/``); then ``comparison.csv`` (one row per case and controller) and
``comparison.png`` (the mean Added, Waiting and Total of each controller). Every success is
re-checked by the independent exact-geometry validator (``mappohr validate``); the script
exits with 1 if one is refuted.
"""

from __future__ import annotations

import argparse
import csv
import sys
from pathlib import Path

import matplotlib

matplotlib.use("Agg")  # draw into files; no screen needed
import matplotlib.pyplot as plt  # noqa: E402

import mappohr  # noqa: E402
from mappohr.control.registry import controller_spec  # noqa: E402
from mappohr.evaluate import evaluate  # noqa: E402
from mappohr.plots import plot_trajectories  # noqa: E402
from mappohr.validate import validate_file  # noqa: E402

HERE = Path(__file__).resolve().parent
FOUR_AIRCRAFT = HERE / "four-aircraft" / "four-aircraft.toml"
COSTS = ("added", "waiting", "total")  # the paper's cost columns, in cells and ticks


def run_controller(name: str, cases: list, out: Path, seed: int, time_limit: float) -> list[dict]:
    """Evaluate one controller on every case, write its files and pictures into ``out / name``;
    return one row per case with its costs and what the validator found."""
    # The offline solvers (cbs, pp, lacam) plan within a time limit per case; the others take none.
    limit = time_limit if controller_spec(name).takes_time_limit else None
    result = evaluate(name, cases, seed=seed, time_limit=limit)  # case i is played with seed + i
    folder = out / name
    _, trajectories = result.write(folder)  # results.csv, agents.csv, trajectories.json
    plot_trajectories(trajectories, folder / "plots")  # one PNG per case
    reports = validate_file(trajectories)  # exact polygon geometry, independent of the grid code
    rows = []
    for metrics, report in zip(result.rows, reports):
        if not metrics.success:
            verdict = "not a success"
        else:
            verdict = "refuted: " + report.problems[0] if report.refuted else "confirmed"
        rows.append({"case": metrics.case, "controller": name, "success": metrics.success,
                     **{k: round(getattr(metrics, k), 2) for k in COSTS}, "validated": verdict})
    return rows


def side_by_side(rows: list[dict], controllers: list[str]) -> str:
    """A text table: one line per case, Total and success of each controller side by side,
    then the number solved and the mean Total of each."""
    cases = list(dict.fromkeys(r["case"] for r in rows))  # in order, once each
    cell = {(r["case"], r["controller"]): r for r in rows}
    width = max(12, *(len(c) for c in cases))
    lines = [f"{'case':<{width}}" + "".join(f"{name + ' Total':>16}{'ok':>4}" for name in controllers)]
    for case in cases:
        lines.append(f"{case:<{width}}" + "".join(
            f"{cell[case, c]['total']:>16.2f}{'yes' if cell[case, c]['success'] else 'no':>4}" for c in controllers))
    solved = "".join(f"{sum(cell[k, c]['success'] for k in cases):>16d}{'':>4}" for c in controllers)
    mean = "".join(f"{sum(cell[k, c]['total'] for k in cases) / len(cases):>16.2f}{'':>4}" for c in controllers)
    return "\n".join(lines + [f"{'solved':<{width}}" + solved, f"{'mean Total':<{width}}" + mean])


def bar_chart(rows: list[dict], controllers: list[str], out: Path) -> Path:
    """Grouped bars: each controller's mean Added, Waiting and Total over the cases."""
    fig, ax = plt.subplots(figsize=(7, 4))
    width = 0.8 / len(controllers)
    for i, name in enumerate(controllers):
        mine = [r for r in rows if r["controller"] == name]
        means = [sum(r[k] for r in mine) / len(mine) for k in COSTS]
        positions = [j + (i - (len(controllers) - 1) / 2) * width for j in range(len(COSTS))]
        bars = ax.bar(positions, means, width, label=f"{name} ({sum(r['success'] for r in mine)}/{len(mine)} solved)")
        ax.bar_label(bars, fmt="%.1f", fontsize=8)
    ax.set_xticks(range(len(COSTS)), ["Added (cells)", "Waiting (ticks)", "Total"])
    ax.set_ylabel("mean per case")
    ax.set_title("Cost of each controller (lower is better)")
    ax.legend()
    fig.tight_layout()
    fig.savefig(out)
    plt.close(fig)
    return out


def main(argv: list[str] | None = None) -> int:
    """Evaluate, validate, tabulate and draw; 1 if a claimed success is refuted."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--controllers", default="dstar,pp", help="comma-separated names (default dstar,pp)")
    parser.add_argument("--cases", default=str(FOUR_AIRCRAFT),
                        help="a scenario file, a folder of them, a built-in suite or a .scen file "
                             "(default: the four-aircraft example)")
    parser.add_argument("--agents", type=int, help="with a MovingAI .scen file: its first N tasks")
    parser.add_argument("--out", type=Path, default=Path("runs") / "compare-controllers",
                        help="output folder (default runs/compare-controllers)")
    parser.add_argument("--seed", type=int, default=0, help="case i is played with seed S + i (default 0)")
    parser.add_argument("--time-limit", type=float, default=10.0,
                        help="seconds per case for the offline solvers cbs, pp, lacam (default 10)")
    args = parser.parse_args(argv)

    controllers = [name.strip() for name in args.controllers.split(",") if name.strip()]
    cases = mappohr.load_cases(args.cases, agents=args.agents)  # raises InputError naming each problem
    args.out.mkdir(parents=True, exist_ok=True)
    rows = []
    for name in controllers:
        print(f"evaluating {name} on {len(cases)} case(s)...", flush=True)
        rows += run_controller(name, cases, args.out, args.seed, args.time_limit)

    with open(args.out / "comparison.csv", "w", newline="", encoding="utf-8") as handle:
        writer = csv.DictWriter(handle, fieldnames=list(rows[0]))
        writer.writeheader()
        writer.writerows(rows)
    chart = bar_chart(rows, controllers, args.out / "comparison.png")

    print()
    print(side_by_side(rows, controllers))
    refuted = [r for r in rows if r["validated"].startswith("refuted")]
    confirmed = sum(r["validated"] == "confirmed" for r in rows)
    print(f"\nvalidator: {confirmed} successes confirmed, {len(refuted)} refuted")
    for r in refuted:
        print(f"  {r['controller']} on {r['case']}: {r['validated']}")
    print(f"wrote {args.out / 'comparison.csv'}, {chart} and, per controller, its evaluation and plots/ in {args.out}")
    return 1 if refuted else 0


if __name__ == "__main__":
    sys.exit(main())
