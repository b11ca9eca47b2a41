"""``mappohr train``: train a registered learner (:mod:`mappohr.learn.registry`)."""

from __future__ import annotations

from ..learn.config import PRESETS
from ..learn.registry import LEARNERS
from ..scenario import load_cases
from ..errors import InputError
from .command import Command, refuse_test_suite


def arguments(parser) -> None:
    """The learner, the cases, the budget, the run folder and the settings one may override."""
    parser.add_argument("--algo", default="mappohr", choices=tuple(LEARNERS))
    parser.add_argument("--cases", nargs="+", default=["airport-train"], metavar="CASES",
                        help="suites, folders or files to train on (default airport-train)")
    parser.add_argument("--steps", type=int, metavar="N", help="environment ticks (default: the preset's)")
    parser.add_argument("--seed", type=int, default=0, metavar="S", help="random seed (default 0)")
    parser.add_argument("--out", required=True, metavar="DIR", help="run folder")
    parser.add_argument("--preset", choices=PRESETS, help=f"default: {PRESETS[0]} (maddpg has only {PRESETS[0]})")
    parser.add_argument("--num-envs", type=int, metavar="K", help="environments stepped together")
    parser.add_argument("--lr", type=float, metavar="LR", help="learning rate (default: the preset's)")
    parser.add_argument("--anneal", action="store_true",
                        help="MAPPO: learning rate and entropy bonus fall linearly to 0 over the run")
    parser.add_argument("--entropy", type=float, metavar="COEF",
                        help="MAPPO: entropy bonus coefficient (default: the preset's, 0.01)")
    parser.add_argument("--resume", action="store_true", help="continue from the last checkpoint in --out")
    parser.add_argument("--quiet", action="store_true", help="no progress bar")


def learners() -> str:
    """The list of learners for the end of --help."""
    width = max(len(name) for name in LEARNERS)
    return "algorithms:\n" + "\n".join(f"  {spec.name:<{width}}  {spec.help}" for spec in LEARNERS.values())


def run(args) -> int:
    """Train; print the last checkpoint's path."""
    from ..learn import train_algo

    refuse_test_suite(args.cases)
    cases = load_cases(args.cases)
    try:
        checkpoint = train_algo(args.algo, cases, args.out, preset=args.preset, steps=args.steps, seed=args.seed,
                                num_envs=args.num_envs, lr=args.lr, anneal=args.anneal or None, entropy=args.entropy,
                                resume=args.resume, progress_bar=not args.quiet)
    except ValueError as err:
        raise InputError.one(args.out, "", str(err)) from None
    print(f"wrote {checkpoint}")
    return 0


COMMAND = Command(
    "train", "train MAPPOHR, an ablation, or MADDPG (on the CPU)",
    "Train a learned planner: a progress bar, out/log.csv, TensorBoard scalars in out/tensorboard, checkpoints "
    "out/checkpoint-<ticks>.pt every few updates and at the end (Ctrl-C saves before it exits). --steps counts "
    "environment ticks. Never the test suite.", arguments, run, epilog=learners)
