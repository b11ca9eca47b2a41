"""``mappohr train``: train a registered learner (:mod:`mappohr.learn.registry`)."""

from __future__ import annotations

import sys

from ..learn.config import MAX_ENVS, PRESETS, SettingError, parse_value
from ..learn.registry import LEARNERS
from ..scenario import load_cases
from ..errors import InputError
from .command import Command, bounded, refuse_test_suite

# The settings that have a flag of their own; every other one is --set NAME=VALUE.
FLAGS = {"steps": "--steps", "seed": "--seed", "num_envs": "--num-envs", "lr": "--lr", "entropy": "--entropy",
         "anneal": "--anneal", "preset": "--preset", "shield": "--shield", "init": "--init", "workers": "--workers",
         "cluster": "--cluster"}


def arguments(parser) -> None:
    """The learner, the cases, the budget, the run folder and the settings one may override."""
    parser.add_argument("--algo", default="mappohr", choices=tuple(LEARNERS))
    parser.add_argument("--cases", nargs="+", default=["airport-train"], metavar="CASES",
                        help="suites, folders or files to train on (default airport-train)")
    parser.add_argument("--agents", type=bounded(int, 1, 100_000), metavar="N",
                        help="a MovingAI .scen file among the cases: its first N tasks (point agents)")
    parser.add_argument("--steps", type=int, metavar="N", help="environment ticks (default: the preset's)")
    parser.add_argument("--seed", type=int, default=0, metavar="S", help="random seed (default 0)")
    parser.add_argument("--out", required=True, metavar="DIR", help="run folder")
    parser.add_argument("--preset", choices=PRESETS, help=f"default: {PRESETS[0]} (maddpg has only {PRESETS[0]})")
    parser.add_argument("--num-envs", type=int, metavar="K", help=f"environments stepped together (1 to {MAX_ENVS})")
    parser.add_argument("--lr", type=float, metavar="LR", help="learning rate (default: the preset's)")
    parser.add_argument("--anneal", action="store_true",
                        help="MAPPO: learning rate and entropy bonus fall linearly to 0 over the run")
    parser.add_argument("--entropy", type=float, metavar="COEF",
                        help="MAPPO: entropy bonus coefficient (default: the preset's, 0.01)")
    parser.add_argument("--shield", action="store_true",
                        help="MAPPO, grid learners: the shield in the loop, each agent's sampled action its first "
                             "choice, pibt's step the joint move played (docs/model.md#the-shield)")
    parser.add_argument("--init", metavar="CHECKPOINT",
                        help="MAPPO: start the actor from this checkpoint's (a clone: mappohr clone); the critic "
                             "starts fresh")
    parser.add_argument("--workers", type=int, metavar="W",
                        help="MAPPO: play each update's episodes in W local processes (at most --num-envs; default "
                             "1, in this process); the updates run here")
    parser.add_argument("--cluster", metavar="ADDRESS",
                        help="MAPPO: play them on the workers of a Dask cluster instead (tcp://host:8786; "
                             'pip install "mappohr[cluster]")')
    parser.add_argument("--set", action="append", default=[], metavar="NAME=VALUE",
                        help="any other setting (a field of TrainSettings or MADDPGSettings), checked like the flags")
    parser.add_argument("--resume", action="store_true", help="continue from the last checkpoint in --out")
    parser.add_argument("--force", action="store_true",
                        help="start a new run in a folder holding another run's files: deletes them first")
    parser.add_argument("--quiet", action="store_true", help="no progress bar")


def learners() -> str:
    """The list of learners for the end of --help."""
    width = max(len(name) for name in LEARNERS)
    return "algorithms:\n" + "\n".join(f"  {spec.name:<{width}}  {spec.help}" for spec in LEARNERS.values())


def overrides(args) -> dict:
    """The settings the flags and ``--set`` give; a setting given twice is refused. The names
    given by ``--set`` are kept in ``args.set_names``, for error lines."""
    from ..learn.config import MADDPGSettings, TrainSettings

    kind = MADDPGSettings if args.algo == "maddpg" else TrainSettings
    given = {"steps": args.steps, "seed": args.seed, "num_envs": args.num_envs, "lr": args.lr,
             "anneal": args.anneal or None, "entropy": args.entropy, "shield": args.shield or None, "init": args.init,
             "workers": args.workers, "cluster": args.cluster}
    if args.algo == "maddpg":  # MAPPO's flags only
        for name in ("anneal", "entropy", "shield", "init", "workers", "cluster"):
            if given.pop(name) is not None:
                raise InputError.one(FLAGS[name], "", "maddpg takes no such setting (MAPPO's only)")
    args.set_names = set()
    for item in args.set:
        name, equals, text = item.partition("=")
        if not equals or not name.strip():
            raise InputError.one("--set", "", f"expected NAME=VALUE, got {item!r}")
        name = name.strip()
        if name in ("algo", "preset"):
            raise InputError.one(f"--set {name}", "", f"give it as --{name}")
        if name in FLAGS and given.get(name) is not None and name != "seed":
            raise InputError.one(f"--set {name}", "", f"given twice (also {FLAGS[name]})")
        args.set_names.add(name)
        try:
            given[name] = parse_value(kind, name, text.strip())
        except SettingError as err:
            raise InputError.one(f"--set {err.field}", "", err.message) from None
    return given


def flag(field: str, set_names: set[str] = frozenset()) -> str:
    """Where a setting came from on the command line, for its error line."""
    return f"--set {field}" if field in set_names or field not in FLAGS else FLAGS[field]


def run(args) -> int:
    """Train; print the last checkpoint's path. Ctrl-C or SIGTERM: saved, one line, exit 130
    or 143; weights no longer finite: one line, exit 1."""
    import signal

    from ..control.classic import dstar_expert
    from ..control.shield import PibtShield
    from ..learn import train_algo
    from ..learn.checkpoint import NonFiniteWeights
    from ..learn.runlog import Interrupted

    if args.force and args.resume:  # one keeps the old run, the other deletes it
        raise InputError.one("--force", "", "not with --resume: --resume continues the run, --force deletes it")
    settings = overrides(args)
    cases = load_cases(args.cases, args.agents)
    refuse_test_suite(cases)
    try:
        checkpoint = train_algo(args.algo, cases, args.out, preset=args.preset, resume=args.resume,
                                force=args.force, progress_bar=not args.quiet, make_expert=dstar_expert,
                                make_shield=PibtShield, **settings)
    except SettingError as err:
        raise InputError.one(flag(err.field, args.set_names), "", err.message) from None
    except InputError:
        raise
    except ValueError as err:
        raise InputError.one(args.out, "", str(err)) from None
    except NonFiniteWeights as err:
        print(err, file=sys.stderr)
        return 1
    except Interrupted as err:
        print(err, file=sys.stderr)
        return 128 + (signal.SIGTERM if err.signal == signal.SIGTERM else signal.SIGINT)
    print(f"wrote {checkpoint}")
    return 0


COMMAND = Command(
    "train", "train MAPPOHR, an ablation, or MADDPG (on the CPU)",
    "Train a learned planner: a progress bar, out/log.csv, TensorBoard scalars in out/tensorboard, checkpoints "
    "out/checkpoint-<ticks>.pt every few updates, every minute and at the end (Ctrl-C or SIGTERM saves before it "
    "exits). --steps counts environment ticks, exactly. One training per folder (out/.lock); a new run into a "
    "folder holding another is refused unless --resume or --force. Never the test suite.", arguments, run,
    epilog=learners)
