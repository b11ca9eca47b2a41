"""``mappohr benchmark``: every controller x case x seed as jobs, here or on a Dask cluster
(:mod:`mappohr.benchmark`)."""

from __future__ import annotations

from pathlib import Path

from ..control.registry import CONTROLLERS, controllers_taking, time_limit_defaults
from ..errors import InputError
from .command import TIME_LIMIT, Command, bounded


def arguments(parser) -> None:
    """The controllers, the suites, the output folder, the seeds, the time limit, where to run, --validate."""
    parser.add_argument("--controllers", required=True, metavar="A,B,...",
                        help=f"comma-separated, of: {', '.join(CONTROLLERS)}; a learned one's name "
                             f"+ -sampled draws its actions (mappo-n-first-sampled)")
    parser.add_argument("--cases", required=True, nargs="+", metavar="SUITE",
                        help="built-in suite names, folders of *.toml or files; the suite column is what is named here")
    parser.add_argument("--out", required=True, metavar="DIR",
                        help="results.csv, summary.csv, summary.md, benchmark.png, benchmark.json, record.json; "
                             "the rows already there are kept and not rerun")
    parser.add_argument("--seeds", type=bounded(int, 1, 1000), default=1, metavar="K",
                        help="evaluation seeds 0..K-1; with seed s, case i of a suite runs with seed s + i, "
                             "as mappohr evaluate --seed s (default 1)")
    parser.add_argument("--time-limit", type=TIME_LIMIT, metavar="SECONDS",
                        help=f"CPU seconds per case, for {', '.join(controllers_taking('takes_time_limit'))} "
                             f"(defaults: {time_limit_defaults()}; pibt-pp's: per planning of everybody); "
                             "the others take none")
    parser.add_argument("--workers", type=bounded(int, 1, 256), metavar="W",
                        help="local worker processes (default 1: in this process, one job at a time, which "
                             "keeps the tick times free of other jobs' load)")
    parser.add_argument("--cluster", metavar="ADDRESS",
                        help="run the jobs on the Dask scheduler at ADDRESS (tcp://HOST:8786) instead; "
                             'needs pip install "mappohr[cluster]"')
    parser.add_argument("--checkpoint", action="append", default=[], metavar="NAME=FILE",
                        help=f"the policy a learned controller plays "
                             f"({', '.join(controllers_taking('takes_checkpoint'))}); "
                             "repeat for several; default: the shipped one, where there is one")
    parser.add_argument("--agents", type=bounded(int, 1, 100_000), metavar="N",
                        help="a MovingAI .scen file among the suites: its first N tasks as one case (point agents)")
    parser.add_argument("--validate", action="store_true",
                        help="re-check every episode with the exact-geometry validator (in its job); "
                             "a refuted success counts as a failure")


def checkpoints(values: list[str]) -> dict[str, str]:
    """``--checkpoint NAME=FILE`` flags as a dict; a name given twice or a flag without ``=`` fails."""
    found: dict[str, str] = {}
    for value in values:
        name, sep, path = value.partition("=")
        if not (sep and name and path):
            raise InputError.one("--checkpoint", "", f"expected NAME=FILE, got {value!r}")
        if name in found:
            raise InputError.one("--checkpoint", "", f"{name} is given twice")
        found[name] = path
    return found


def run(args) -> int:
    """Run, then print the summary table and what was written."""
    from ..benchmark import BenchmarkSettings, benchmark, summary_markdown
    from ..executors import Execution

    if args.cluster and args.workers is not None:
        raise InputError.one("--workers", "", "the cluster has its own workers: give --workers or --cluster, not both")
    settings = BenchmarkSettings(tuple(c.strip() for c in args.controllers.split(",") if c.strip()),
                                 tuple(args.cases), Path(args.out), args.seeds, args.time_limit, args.validate,
                                 Execution(1 if args.workers is None else args.workers, args.cluster), progress=True,
                                 checkpoints=checkpoints(args.checkpoint), scen_agents=args.agents)
    result = benchmark(settings)
    print(summary_markdown(result.summary))
    where = settings.execution.describe()
    print(f"ran {result.ran} episodes on {where}, kept {result.kept} from {result.out}; "
          f"wrote {', '.join(p.name for p in result.files)}")
    return 0


COMMAND = Command(
    "benchmark", "every controller x case x seed, locally or on a Dask cluster: results, summary, figures",
    "Play every controller on every case of every suite for every seed, one job per episode, longest first "
    "(agents x tick limit), in this process, in --workers local processes or on a Dask cluster (--cluster). "
    "OUT/results.csv gets one row per episode (the columns of evaluate, n_agents, seed, reason and solve_s among "
    "them, then suite, map, tick_ms_p50, tick_ms_p99, tick_ms_mean, tick_ms_max, validated), rewritten as jobs finish; a rerun keeps the rows there and "
    "runs only the missing ones. OUT/summary.csv and summary.md give per controller and suite the success rate and "
    "mean Added, Waiting and Total over all episodes and over those every controller solved, and solve and tick "
    "times; OUT/benchmark.png draws success rate, Total and tick time against the number of agents.",
    arguments, run)
