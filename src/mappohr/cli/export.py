"""``mappohr export``: a learned policy's actor as an ONNX file (:mod:`mappohr.control.export`)."""

from __future__ import annotations

from ..errors import InputError
from ..learn.registry import LEARNERS
from .command import Command, output_file


def arguments(parser) -> None:
    """The checkpoint (or the shipped policy of an algorithm) and the file to write."""
    parser.add_argument("--checkpoint", metavar="FILE",
                        help="a checkpoint or policy file of mappohr train (default: the shipped policy of --algo)")
    parser.add_argument("--algo", choices=tuple(LEARNERS),
                        help="whose shipped policy, without --checkpoint (default mappohr); with it, the algorithm "
                             "the file must hold")
    parser.add_argument("--out", required=True, metavar="FILE.onnx", help="the ONNX file to write")


def run(args) -> int:
    """Export; print the path written."""
    from ..control.export import export_onnx  # torch: only when exporting

    out = output_file(args.out, (".onnx",))
    try:
        written = export_onnx(out, args.checkpoint, args.algo)
    except OSError as err:  # the checkpoint's errors are InputErrors already: this is the writing
        raise InputError.one("--out", str(out), f"cannot write it: {err.strerror or err}") from None
    print(f"wrote {written}")
    return 0


COMMAND = Command(
    "export", "write a learned policy's actor as an ONNX file, to run without torch",
    "Write the shared actor of a MAPPO checkpoint (any MAPPO variant; by default the shipped MAPPOHR policy, "
    "with --algo another shipped one) as ONNX: one step for a batch of agents, inputs observation, action_mask "
    "(int8) and hidden (the GRU state), outputs logits (masked), action (greedy) and hidden_out; the policy's "
    "layout in its metadata. The graph is checked against the actor before the file is written. Play it with "
    "mappohr evaluate --controller onnx --checkpoint FILE.onnx (MAPPOHR's), or under a shield with --controller "
    "mappo-n-shield --checkpoint FILE.onnx (mappo-n's). Needs pip install \"mappohr[export]\".",
    arguments, run)
