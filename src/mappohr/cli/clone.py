"""``mappohr clone``: behaviour cloning of an expert's demonstrations into a checkpoint
(:mod:`mappohr.learn.imitation`)."""

from __future__ import annotations

from .command import SEED, Command, bounded, output_folder


def arguments(parser) -> None:
    """The demonstrations file, the training's few settings, the folder to write."""
    from ..learn.config import CloneSettings  # no torch: --help stays quick

    defaults = CloneSettings()
    parser.add_argument("--demonstrations", required=True, nargs="+", metavar="FILE.npz",
                        help="files of mappohr demonstrations, of one learner: several are cloned as one "
                             "(say, an expert's episodes and the states a learner reached, as DAgger does)")
    parser.add_argument("--epochs", type=bounded(int, 1, 100_000), default=defaults.epochs, metavar="E",
                        help=f"passes over the training rows (default {defaults.epochs})")
    parser.add_argument("--hidden", type=bounded(int, 1, 4096), default=defaults.hidden, metavar="H",
                        help=f"the actor's width (default {defaults.hidden})")
    parser.add_argument("--seed", type=SEED, default=0, metavar="S", help="the held-out draw and the weights (default 0)")
    parser.add_argument("--out", required=True, metavar="DIR", help="the folder to write the checkpoint to")


def run(args) -> int:
    """Clone; print each epoch's loss and held-out accuracy, and the checkpoint written."""
    from ..demonstrations import combined
    from ..errors import InputError
    from ..learn.config import CloneSettings
    from ..learn.imitation import clone

    out = output_folder(args.out)
    demos = combined(args.demonstrations)
    try:
        path, history, baseline = clone(demos, out, CloneSettings(epochs=args.epochs, hidden=args.hidden,
                                                                  seed=args.seed))
    except ValueError as err:
        raise InputError.one(", ".join(args.demonstrations), "demonstrations", str(err)) from None
    for epoch in history:
        print(f"epoch {epoch.epoch}: loss {epoch.loss:.4f}, held-out accuracy {epoch.accuracy:.3f}")
    print(f"the expert's most common action alone: {baseline:.3f} of the held-out rows")
    learner = demos.meta["learner"]
    print(f"wrote {path} (play it with --controller {learner}, {learner}-first or {learner}-shield --checkpoint "
          f"{path}; fine-tune it with mappohr train --algo {learner} --shield --init {path})")
    return 0


COMMAND = Command(
    "clone", "behaviour cloning: an actor taught to take an expert's actions, from mappohr demonstrations",
    "Train a MAPPO actor on a demonstrations file (cross-entropy to the expert's action under the mask, "
    "sequences of 16 ticks) with a fifth of its episodes held out, and write a checkpoint that the learned "
    "controllers and the shields play, and that mappohr train --init fine-tunes.", arguments, run)
