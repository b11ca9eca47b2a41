"""``mappohr evaluate``: run a controller over a suite; every controller it knows comes from the
registry of :mod:`mappohr.control.registry`."""

from __future__ import annotations

from ..control.registry import CONTROLLERS, controllers_taking, time_limit_defaults
from ..errors import InputError
from .command import SEED, TIME_LIMIT, Command, bounded, output_folder


def _taking(flag: str) -> str:
    return ", ".join(controllers_taking(flag))


def arguments(parser) -> None:
    """The controller, the cases, its options, the output folder and the seed."""
    parser.add_argument("--controller", required=True, metavar="NAME",
                        help=f"one of {', '.join(CONTROLLERS)} (each described below)")
    parser.add_argument("--cases", required=True, metavar="CASES",
                        help="a suite name, a folder, a file, or a MovingAI .scen file (with --agents)")
    parser.add_argument("--agents", type=bounded(int, 1, 100_000), metavar="N",
                        help="a .scen file's first N tasks, as point agents with no safety distance")
    parser.add_argument("--checkpoint", metavar="FILE",
                        help=f"the policy of a learned controller ({_taking('takes_checkpoint')}); "
                             "default: the shipped one, where there is one")
    parser.add_argument("--time-limit", type=TIME_LIMIT, metavar="SECONDS",
                        help=f"CPU seconds per case, for {_taking('takes_time_limit')} (defaults: {time_limit_defaults()}): "
                             "past it the case counts as failed; lacam stops sooner once its plan is proved "
                             "optimal or out of patience; for pibt-pp, seconds per planning of everybody "
                             "(when one fails, pibt plays on)")
    parser.add_argument("--sample", action="store_true",
                        help=f"{_taking('sampleable')}: draw each decision from the policy, seeded by --seed, "
                             "instead of the greedy action the evaluation is defined with")
    parser.add_argument("--out", metavar="DIR", help="where to write the files (default runs/evaluate-NAME)")
    parser.add_argument("--seed", type=SEED, default=0, metavar="S", help="case i runs with seed S + i (default 0)")


def controllers() -> str:
    """The list of controllers for the end of --help: name, environment, help line."""
    width = max(len(name) for name in CONTROLLERS)
    environment = max(len(spec.environment()) for spec in CONTROLLERS.values())
    return "controllers (name, the environment it runs in, what it does):\n" + "\n".join(
        f"  {spec.name:<{width}}  {spec.environment():<{environment}}  {spec.help}" for spec in CONTROLLERS.values())


def run(args) -> int:
    """The table on stdout, the files in --out."""
    from ..control import make_controller
    from ..evaluate import evaluate
    from ..planning.guides import unreachable_goals
    from ..scenario import load_cases

    out = output_folder(args.out or f"runs/evaluate-{args.controller}")
    cases = load_cases(args.cases, args.agents)
    unreachable = [problem for case in cases for problem in unreachable_goals(case)]
    if unreachable:  # no controller could solve such a case: the scenario is at fault
        raise InputError(unreachable)
    try:
        controller = make_controller(args.controller, args.checkpoint, args.time_limit, args.sample)
        result = evaluate(controller, cases, args.seed, progress=True)
    except InputError:
        raise
    except ValueError as err:  # an unknown controller, an option it does not take, a checkpoint that does not fit
        raise InputError.one("--controller", "", str(err)) from None
    print(result.table())
    results, trajectories = result.write(out)
    print(f"{result.successes} of {len(result.rows)} cases solved; wrote {results} and {trajectories}")
    return 0


COMMAND = Command(
    "evaluate", "run a controller over a suite: the paper's table, results.csv, trajectories.json",
    "Run a controller on every case and print the paper's table (Case, Added, Planning, Waiting, Total, "
    "Success, Expansions, then Total and Mean rows); write results.csv and trajectories.json to --out. "
    "Exit 0 when it ran, whatever the successes.", arguments, run, epilog=controllers)
