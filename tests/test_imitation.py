"""Behaviour cloning from pibt-pp's demonstrations: the actor learns to take the expert's
actions on episodes it never saw far better than the expert's most common action does, and
the checkpoint plays as mappo and under the shield, and a training can start from it."""

import numpy as np
import pytest
import torch

from mappohr import load_cases
from mappohr.control.learned import LearnedController
from mappohr.control.shield import ShieldedController
from mappohr.demonstrations import record_demonstrations
from mappohr.errors import InputError
from mappohr.evaluate import evaluate
from mappohr.learn.checkpoint import read
from mappohr.learn.config import CloneSettings
from mappohr.learn.imitation import _chunks, clone
from mappohr.learn.registry import train_algo


@pytest.mark.slow
def test_a_cloned_actor_takes_the_expert_s_actions_on_held_out_episodes(tmp_path):
    demos = record_demonstrations(load_cases("airport-4-train")[:8], "pibt-pp", "mappo", seed=0)
    path, history, baseline = clone(demos, tmp_path, CloneSettings(epochs=15, hidden=64, seed=0))
    assert history[-1].accuracy > baseline + 0.2, (history[-1], baseline)  # far above ignoring the inputs
    assert history[-1].loss < history[0].loss
    LearnedController("mappo", str(path))  # a mappo checkpoint: it loads as one
    result = evaluate(ShieldedController(str(path)), load_cases("airport-4-train")[8:9])
    assert len(result.rows) == 1 and result.cases[0]["mode"] == "grid"


def test_chunks_cover_every_row_once_in_tick_order_per_agent():
    class Rows:
        episodes = np.array([0, 0, 0, 0, 1, 1, 0])
        agents = np.array([0, 1, 0, 1, 0, 0, 0])
        ticks = np.array([0, 0, 1, 1, 0, 1, 2])
    pieces = _chunks(Rows, np.arange(7), 2)
    assert sorted(np.concatenate(pieces).tolist()) == list(range(7))
    assert [p.tolist() for p in pieces] == [[0, 2], [6], [1, 3], [4, 5]]


@pytest.mark.slow
def test_a_training_can_start_its_actor_from_another_checkpoint(tmp_path):
    """``init``: the actor starts as the given checkpoint's (not as the run's own seed would
    make it), and while the critic warms up only the critic learns; a checkpoint of another
    observation is refused in one line."""
    cases = load_cases("airport-examples")
    first = train_algo("mappo-n", cases, tmp_path / "a", steps=0, num_envs=1, seed=1, progress_bar=False)
    started = train_algo("mappo-n", cases, tmp_path / "b", steps=300, ticks_per_update=50, tick_limit=50,
                         num_envs=1, seed=2, init=str(first), critic_warmup=100, progress_bar=False)
    fresh = train_algo("mappo-n", cases, tmp_path / "c", steps=0, num_envs=1, seed=2, progress_bar=False)
    same = lambda a, b, net: all(torch.equal(read(a)[net][k], read(b)[net][k]) for k in read(a)[net])
    assert same(started, first, "actor") and not same(fresh, first, "actor")
    assert not same(started, fresh, "critic"), "the critic learned"
    other = train_algo("mappo", cases, tmp_path / "d", steps=0, num_envs=1, progress_bar=False)
    with pytest.raises(InputError, match="does not fit the environment"):
        train_algo("mappo-n", cases, tmp_path / "e", steps=0, num_envs=1, init=str(other), progress_bar=False)
