"""Rollouts in worker processes (``mappohr train --workers``): the same samples whichever
process plays a share, the tick budget kept exactly, and a training that runs there with the
shield in the loop."""

import numpy as np
import pytest
import torch

from mappohr import load_cases
from mappohr.control.shield import PibtShield
from mappohr.executors import Execution, Workers
from mappohr.learn.config import SettingError, TrainSettings
from mappohr.learn.mappo import Learner, Progress, Rollouts, critic_size, make_slots, rollout_in
from mappohr.learn.registry import train_algo


def _samples(execution, settings, cases, shield=None):
    probe = make_slots(cases, settings, None, [0])[0].env
    torch.manual_seed(0)
    learner = Learner.build(settings, probe.layout.size, critic_size(probe, settings), probe.n_actions)
    progress = Progress()
    with Workers(execution, Rollouts(cases, settings, shield, None)) as workers:
        sequences, episodes = rollout_in(workers, learner, settings, np.random.default_rng(3), progress, 10**6)
    return sequences, episodes, progress


@pytest.mark.slow
def test_the_shares_give_the_same_samples_in_this_process_or_in_two_workers():
    # Without the shield: its plannings stop by the clock, which the load of the machine moves.
    settings = TrainSettings(algo="mappo-n", num_envs=2, workers=2, ticks_per_update=300, seed=0)
    cases = load_cases("airport-8-train")[:4]
    here = _samples(Execution(1), settings, cases)
    there = _samples(Execution(2), settings, cases)
    flat = lambda result: [(s.action, s.reward, s.obs.tobytes()) for seq in result[0] for s in seq]
    assert flat(here) == flat(there) and len(flat(here)) > 200
    # The networks' outputs agree to float32's last digits (torch's CPU kernels vary with memory layout).
    numbers = lambda result: [x for seq in result[0] for s in seq for x in (s.logprob, s.value)]
    assert numbers(here) == pytest.approx(numbers(there), rel=1e-5, abs=1e-6)
    assert here[2].ticks == there[2].ticks == 300  # the update's ticks, split between the shares
    assert here[2].decisions == len(flat(here))


@pytest.mark.slow
def test_a_training_in_two_workers_keeps_its_budget(tmp_path):
    path = train_algo("mappo-n", load_cases("airport-8-train")[:3], tmp_path / "run", steps=300, num_envs=2,
                      workers=2, shield=True, ticks_per_update=200, progress_bar=False, make_shield=PibtShield)
    assert path.name == "checkpoint-0000000300.pt"
    with pytest.raises(SettingError, match="at most num_envs"):
        TrainSettings(num_envs=2, workers=3)
