"""``mappohr demonstrations``: an expert's actions as a learner sees them, one file for
behaviour cloning (:mod:`mappohr.demonstrations`)."""

from __future__ import annotations

from ..errors import InputError
from ..learn.config import VARIANTS
from .command import SEED, TIME_LIMIT, Command, bounded, output_file


def arguments(parser) -> None:
    """The expert, the learner, the cases, the seed and the file to write."""
    parser.add_argument("--cases", required=True, nargs="+", metavar="CASES",
                        help="suites, folders or files to play (never a test suite: use the -train suites "
                             "or generated cases)")
    parser.add_argument("--expert", default="pibt-pp", metavar="NAME",
                        help="a controller that acts in the learner's actions (default pibt-pp)")
    parser.add_argument("--learner", default="mappo", choices=tuple(v for v in VARIANTS if VARIANTS[v].mode == "grid"),
                        help="whose environment the rows are seen in (default mappo)")
    parser.add_argument("--time-limit", type=TIME_LIMIT, metavar="SECONDS",
                        help="the expert's time limit, where it takes one (pibt-pp: per planning of everybody)")
    parser.add_argument("--seed", type=SEED, default=0, metavar="S", help="case i runs with seed S + i (default 0)")
    parser.add_argument("--from", dest="reached_by", metavar="CONTROLLER",
                        help="also from the states this controller reaches (the learner under its shield, "
                             "e.g. mappo-n-first): it plays each case, every --every ticks the world becomes a "
                             "case of its own, and the expert plays on from there (DAgger)")
    parser.add_argument("--checkpoint", metavar="FILE", help="the policy --from plays (default: its shipped one)")
    parser.add_argument("--every", type=bounded(int, 1, 1_000_000), default=50, metavar="T",
                        help="ticks between two states of --from (default 50)")
    parser.add_argument("--solved-only", action="store_true",
                        help="keep the rows of the episodes the expert solved only")
    parser.add_argument("--out", required=True, metavar="FILE.npz", help="the file to write")


def run(args) -> int:
    """Record and write; say how many rows from how many cases, and how many the expert solved."""
    from ..control import make_controller
    from ..demonstrations import reached_states, record_demonstrations
    from ..scenario import load_cases, test_suite_holding

    out = output_file(args.out, (".npz",))
    cases = [case for spec in args.cases for case in load_cases(spec)]
    held_out = sorted({suite for suite in map(test_suite_holding, cases) if suite})
    if held_out:
        raise InputError.one("--cases", ", ".join(held_out), "a test suite: results are judged on it, "
                             "so no learner may see it (use the -train suites or generated cases)")
    if args.checkpoint and not args.reached_by:
        raise InputError.one("--checkpoint", args.checkpoint, "is the policy of --from, which is not given")
    given = len(cases)
    if args.reached_by:
        try:
            controller = make_controller(args.reached_by, checkpoint=args.checkpoint)
        except InputError:  # a checkpoint's problem, naming its file
            raise
        except ValueError as err:  # an unknown controller, or one that takes no checkpoint
            raise InputError.one("--from", args.reached_by, str(err)) from None
        cases += reached_states(cases, controller, args.every, args.seed, progress=True)
    try:
        demos = record_demonstrations(cases, args.expert, args.learner, args.seed, args.time_limit, progress=True,
                                      solved_only=args.solved_only)
    except ValueError as err:  # an unknown expert, or one of another action space
        raise InputError.one("--expert", args.expert, str(err)) from None
    if args.reached_by:
        demos.meta["reached_by"] = {"controller": args.reached_by, "checkpoint": args.checkpoint, "every": args.every}
        demos.meta["given_cases"] = given
    written = demos.save(out)
    solved = sum(case["solved"] for case in demos.meta["cases"])
    states = f" ({len(cases) - given} of them states {args.reached_by} reached)" if args.reached_by else ""
    kept = ", their rows only" if args.solved_only else ""
    print(f"wrote {written}: {len(demos.actions):,} rows from {len(cases)} cases{states}, {solved} solved by "
          f"{args.expert}{kept}")
    return 0


COMMAND = Command(
    "demonstrations", "an expert's actions as a learner sees them: one .npz file for behaviour cloning",
    "Play an expert controller (default pibt-pp) on every case in a learner's environment (default mappo's: "
    "the grid moves and Wait) and write every agent's observation, action mask and expert action at every "
    "tick to one compressed .npz file, with what made it. Test suites are refused.", arguments, run)
