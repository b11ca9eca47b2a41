"""``mappohr export``: MAPPO's shared actor as an ONNX file, one step of it for a batch of agents,
to be played without torch (:mod:`mappohr.control.onnx` says what the file holds).

Only the recurrent actors of the MAPPO variants are exported; MADDPG's (one network per agent)
are not. The graph is made by torch's TorchScript exporter: it exists in every torch the
project supports (from 2.1 on), takes a third of a second and needs no onnxscript, where the
newer ``dynamo`` exporter takes seconds and needs onnxscript. Whatever exporter made it, the
graph is checked against the actor before the file is written: an exporter that changes what
the actor computes cannot slip through.
"""

from __future__ import annotations

import inspect
import io
import os
import warnings
from pathlib import Path

import torch
from torch import nn

from ..errors import InputError
from ..files import atomic_write
from ..learn.checkpoint import DIGEST, read
from ..learn.config import ALGOS
from ..learn.networks import RecurrentMLP, masked_logits
from ..learn.registry import shipped_policy
from .learned import recurrent_actor
from .onnx import EXPORT_EXTRA, INPUTS, OUTPUTS, OnnxPolicy, metadata_props, onnxruntime

OPSET = 17  # the first with LayerNormalization: the actor's input norm stays one node
TOLERANCE = 1e-4  # the largest |difference| of a logit or GRU state to torch an export may have


class ActorStep(nn.Module):
    """One step of the actor as the graph computes it: masked logits, the greedy action and the
    next GRU state, as :class:`~mappohr.control.learned.LearnedController` takes them."""

    def __init__(self, actor: RecurrentMLP):
        super().__init__()
        self.actor = actor

    def forward(self, observation: torch.Tensor, action_mask: torch.Tensor, hidden: torch.Tensor):
        """(B, D) float, (B, A) int8, (B, H) float -> (B, A) logits, (B,) actions, (B, H) state."""
        logits, hidden_out = self.actor.step(observation, hidden)
        logits = masked_logits(logits, action_mask.float())  # a float compare: every runtime has it for int8 too
        return logits, logits.argmax(-1), hidden_out


def _onnx():
    try:
        import onnx
    except ImportError:
        raise InputError.one("export", "", f"needs onnx and onnxruntime, which are not installed: {EXPORT_EXTRA}") \
            from None
    return onnx


def _graph(actor: RecurrentMLP, batch: int = 2) -> bytes:
    """The serialized graph of :class:`ActorStep`, its batch axis dynamic."""
    example = (torch.zeros(batch, actor.inputs), torch.ones(batch, actor.outputs, dtype=torch.int8),
               torch.zeros(batch, actor.hidden))
    # The TorchScript exporter by name where torch has the choice (from 2.5 on the default is dynamo).
    choice = {"dynamo": False} if "dynamo" in inspect.signature(torch.onnx.export).parameters else {}
    buffer = io.BytesIO()
    with warnings.catch_warnings():
        # Its deprecation notice, and a GRU caution about a batch size baked in with no initial
        # state: the state is an input here, and the tests run other batch sizes.
        warnings.simplefilter("ignore")
        torch.onnx.export(ActorStep(actor), example, buffer, input_names=list(INPUTS), output_names=list(OUTPUTS),
                          dynamic_axes={name: {0: "batch"} for name in INPUTS + OUTPUTS}, opset_version=OPSET,
                          **choice)
    return buffer.getvalue()


@torch.no_grad()
def check_export(actor: RecurrentMLP, policy: OnnxPolicy, batch: int = 64, seed: int = 0) -> float:
    """The largest |difference| between the actor and its export over a random batch (logits and
    GRU states); a difference over :data:`TOLERANCE`, or another greedy action, raises."""
    generator = torch.Generator().manual_seed(seed)
    observation = torch.randn(batch, actor.inputs, generator=generator)
    mask = (torch.rand(batch, actor.outputs, generator=generator) < 0.7).to(torch.int8)
    mask[:, 0] = 1  # the environment always allows something
    hidden = torch.rand(batch, actor.hidden, generator=generator) * 2 - 1  # a GRU state lies in (-1, 1)
    logits, action, hidden_out = ActorStep(actor)(observation, mask, hidden)
    got = policy.step(observation.numpy(), mask.numpy(), hidden.numpy())
    worst = max(float((torch.from_numpy(g) - want).abs().max()) for g, want in ((got[0], logits), (got[2], hidden_out)))
    top = logits.topk(min(2, actor.outputs), -1).values
    clear = (top[:, 0] - top[:, -1] > 2 * TOLERANCE).numpy()  # no near-tie: both must pick the same
    if not worst <= TOLERANCE or (got[1] != action.numpy())[clear].any():
        raise RuntimeError(f"the exported graph differs from the actor (by {worst:g}, tolerance {TOLERANCE:g}): "
                           "an exporter bug; the file was not written")
    return worst


def export_onnx(out: str | os.PathLike, checkpoint: str | os.PathLike | None = None, algo: str | None = None) -> Path:
    """Write the actor of ``checkpoint`` (a training checkpoint or a policy file; by default the
    shipped policy of ``algo``, or of mappohr) to ``out`` as ONNX, with its layout in the
    metadata, after checking the graph against the actor. Written atomically. ``algo`` with a
    checkpoint: the algorithm the file must hold."""
    onnx = _onnx()
    onnxruntime()  # the check before writing needs it: say so before any work
    if algo is not None and algo not in ALGOS:
        raise InputError.one("--algo", "", f"{algo}: only the recurrent actors of {', '.join(ALGOS)} are exported")
    path = Path(checkpoint) if checkpoint is not None else shipped_policy(algo or "mappohr")
    if checkpoint is None and not path.exists():
        raise InputError.one("--checkpoint", "", f"no shipped policy for {algo or 'mappohr'}: give --checkpoint FILE")
    data = read(path)
    trained = data["settings"]["algo"]
    if trained not in ALGOS:
        raise InputError.one(path, "checkpoint", f"a {trained} checkpoint: only the recurrent actors of "
                                                 f"{', '.join(ALGOS)} are exported")
    if algo is not None and trained != algo:
        raise InputError.one(path, "checkpoint", f"a {trained} checkpoint, not {algo}")
    actor, layout = recurrent_actor(data, path)
    model = onnx.load_from_string(_graph(actor))
    from .. import __version__

    props = {**metadata_props(layout), "mappohr_version": __version__, "checkpoint_digest": str(data.get(DIGEST, ""))}
    onnx.helper.set_model_props(model, props)
    model.doc_string = (f"mappohr {trained} actor, one step: observation (B, {layout['observation']}) float32, "
                        f"action_mask (B, {layout['actions']}) int8 (1 allowed), hidden (B, {layout['hidden']}) "
                        "float32 -> logits (masked), action (greedy, int64), hidden_out")
    onnx.checker.check_model(model)

    def write(tmp: str) -> None:
        onnx.save(model, tmp)
        check_export(actor, OnnxPolicy(tmp))

    return atomic_write(out, write)
