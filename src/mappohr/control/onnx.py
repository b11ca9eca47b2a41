"""An exported actor (``mappohr export``, :mod:`mappohr.control.export`) played with onnxruntime
and numpy alone: nothing here imports torch, so a policy runs where torch is not installed.

The file (docs/model.md#file-formats) is one step of MAPPO's shared actor for a batch of B agents:

=============  ===========  =======  ==================================================
name           shape        type     what
=============  ===========  =======  ==================================================
observation    (B, D)       float32  each agent's observation vector
action_mask    (B, A)       int8     the environment's mask: 1 allowed, 0 forbidden
hidden         (B, H)       float32  each agent's GRU state (zeros at the episode start)
logits         (B, A)       float32  the actor's logits, forbidden actions at -1e9
action         (B,)         int64    the greedy action: the first largest logit
hidden_out     (B, H)       float32  the GRU state after this step
=============  ===========  =======  ==================================================

Its ``metadata_props`` hold ``format`` (:data:`FORMAT`) and the policy's layout, one key each
(``observation``, ``actions``, ``hidden``, ``mode``, ``k_nearest``, ``lookahead``, ``algo``,
``agents`` where the checkpoint has it), as text, integers in decimal; and the exporting
``mappohr_version`` and the source's ``checkpoint_digest``.
"""

from __future__ import annotations

import os
import re
from pathlib import Path

import numpy as np

from ..errors import InputError
from .base import PolicyController
from ..learn.config import ALGOS, env_settings

INPUTS = ("observation", "action_mask", "hidden")
OUTPUTS = ("logits", "action", "hidden_out")
FORMAT = "mappohr-actor-onnx/1"  # the metadata "format": a runner checks it before anything else
SIZES = ("observation", "actions", "hidden", "k_nearest", "lookahead")  # the layout's sizes, positive integers
EXPORT_EXTRA = 'pip install "mappohr[export]"'


def onnxruntime():
    """The onnxruntime module, or a one-line error saying how to install it."""
    try:
        import onnxruntime
    except ImportError:
        raise InputError.one("onnx", "", f"needs onnxruntime, which is not installed: {EXPORT_EXTRA}") from None
    return onnxruntime


def metadata_props(layout: dict) -> dict[str, str]:
    """A layout as ``metadata_props`` text (integers in decimal), with :data:`FORMAT`."""
    return {"format": FORMAT, **{key: str(value) for key, value in layout.items()}}


def read_metadata(props: dict[str, str]) -> dict:
    """``metadata_props`` back to a layout: text that is an integer becomes one (``format``
    and the version facts are left out)."""
    return {key: int(text) if re.fullmatch(r"-?\d+", text) else text for key, text in props.items()
            if key not in ("format", "mappohr_version", "checkpoint_digest")}


def _problem(path, message: str) -> InputError:
    return InputError.one(path, "onnx", message)


class OnnxPolicy:
    """The actor of an exported file: :meth:`step` for a batch of agents, ``layout`` for what it
    reads and writes. A file that is not such an export fails in one line naming it."""

    def __init__(self, path: str | os.PathLike):
        ort = onnxruntime()
        self.path = Path(path)
        if self.path.is_dir():
            raise InputError.one(self.path, "", "a folder, not an ONNX file")
        if not self.path.is_file():
            raise InputError.one(self.path, "", "no such ONNX file")
        options = ort.SessionOptions()
        # A batch is a handful of agents: handing it to several threads costs more than it saves.
        options.intra_op_num_threads = options.inter_op_num_threads = 1
        options.log_severity_level = 3  # onnxruntime's warnings would precede our own one-line errors
        try:
            self.session = ort.InferenceSession(str(self.path), options, providers=["CPUExecutionProvider"])
        except Exception as err:  # onnxruntime raises its own types for a file it cannot parse
            # "[ONNXRuntimeError] : 7 : INVALID_PROTOBUF : Load model from PATH failed:Protobuf parsing failed."
            reason = (str(err).strip().splitlines() or [type(err).__name__])[0].rsplit("failed:", 1)[-1]
            reason = reason.strip().rstrip(".")[:120]
            raise _problem(self.path, f"not an ONNX model, or a damaged one ({reason})") from None
        props = self.session.get_modelmeta().custom_metadata_map
        if props.get("format") != FORMAT:
            raise _problem(self.path, f"not an actor written by mappohr export (its metadata has no format {FORMAT})")
        self.layout = read_metadata(props)
        bad = [k for k in SIZES if not isinstance(self.layout.get(k), int) or self.layout[k] <= 0]
        if bad or self.layout.get("algo") not in ALGOS:
            what = f"no valid {', '.join(bad)}" if bad else f"an unknown algo {self.layout.get('algo')!r}"
            raise _problem(self.path, f"its metadata has {what}")
        self.algo = self.layout["algo"]
        self._check_graph()

    def _check_graph(self) -> None:
        """The graph's inputs and outputs are the interface's, of the sizes its metadata gives."""
        d, a, h = (self.layout[k] for k in ("observation", "actions", "hidden"))
        wanted = {"observation": ("tensor(float)", d), "action_mask": ("tensor(int8)", a),
                  "hidden": ("tensor(float)", h), "logits": ("tensor(float)", a), "action": ("tensor(int64)", None),
                  "hidden_out": ("tensor(float)", h)}
        found = {**{x.name: x for x in self.session.get_inputs()}, **{x.name: x for x in self.session.get_outputs()}}
        if [x.name for x in self.session.get_inputs()] != list(INPUTS) or set(found) != set(wanted):
            raise _problem(self.path, f"its graph has the inputs and outputs {', '.join(found)}, "
                                      f"not {', '.join(INPUTS + OUTPUTS)}")
        for name, (kind, size) in wanted.items():
            shape = found[name].shape
            if found[name].type != kind or len(shape) != (1 if size is None else 2) or (size and shape[1] != size):
                raise _problem(self.path, f"its {name} is {found[name].type} {shape}, its metadata needs "
                                          f"{kind} [batch{', ' + str(size) if size else ''}]")

    def initial_hidden(self, agents: int) -> np.ndarray:
        """The GRU states of ``agents`` agents at the start of an episode: zeros."""
        return np.zeros((agents, self.layout["hidden"]), dtype=np.float32)

    def step(self, observation, action_mask, hidden) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """One decision of a batch: (B, D) observations, (B, A) masks, (B, H) GRU states ->
        masked logits (B, A), greedy actions (B,), the next GRU states (B, H)."""
        feed = {"observation": np.ascontiguousarray(observation, dtype=np.float32),
                "action_mask": np.ascontiguousarray(action_mask, dtype=np.int8),
                "hidden": np.ascontiguousarray(hidden, dtype=np.float32)}
        logits, action, hidden_out = self.session.run(list(OUTPUTS), feed)
        return logits, action, hidden_out


class OnnxController(PolicyController):
    """An exported actor acting greedily at each agent's decisions, as
    :class:`~mappohr.control.learned.LearnedController` does with the checkpoint it came from
    (both are :class:`~.base.PolicyController`). It runs under the environment of the policy's
    algorithm."""

    def __init__(self, path: str | os.PathLike, name: str = "onnx"):
        self.policy = OnnxPolicy(path)
        self.name, self.path, self.layout = name, self.policy.path, self.policy.layout
        self.settings = env_settings(self.layout["algo"])
