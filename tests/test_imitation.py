"""Behaviour cloning from pibt-pp's demonstrations: the actor learns to take the expert's
actions on episodes it never saw far better than the expert's most common action does, and
the checkpoint plays as mappo and under the shield."""

import numpy as np
import pytest

from mappohr import load_cases
from mappohr.control.learned import LearnedController
from mappohr.control.shield import ShieldedController
from mappohr.demonstrations import record_demonstrations
from mappohr.evaluate import evaluate
from mappohr.learn.config import CloneSettings
from mappohr.learn.imitation import _chunks, clone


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
