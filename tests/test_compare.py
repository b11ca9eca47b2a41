"""MADDPG and the learning comparison."""

import json

import numpy as np
import pytest
import torch
from PIL import Image

from mappohr import load_cases
from mappohr.cli import main
from mappohr.evaluate import evaluate
from mappohr.learn.checkpoint import latest_checkpoint, read
from mappohr.learn.maddpg import MADDPG, MADDPGSettings, ReplayBuffer, gumbel_one_hot, train_maddpg


def test_gumbel_one_hot_is_hard_forward_and_soft_backward():
    logits = torch.tensor([[0.5, 2.0, -1.0]], requires_grad=True)
    sample = gumbel_one_hot(logits, 1.0, torch.Generator().manual_seed(0))
    values = sample.detach().flatten()
    assert values.sum().item() == pytest.approx(1.0) and ((values - values.round()).abs() < 1e-6).all()
    (sample * torch.tensor([1.0, 2.0, 3.0])).sum().backward()
    assert logits.grad is not None and logits.grad.abs().sum() > 0


def test_masked_actions_are_never_taken_while_exploring():
    learner = MADDPG(MADDPGSettings(), agents=2, observation=5, actions=9)
    generator = torch.Generator().manual_seed(1)
    masks = np.zeros((2, 9), np.float32)
    masks[0, [2, 8]] = masks[1, [0]] = 1
    for _ in range(200):
        chosen = learner.act(np.random.default_rng(0).random((2, 5), dtype=np.float32), masks, True, generator)
        assert chosen[0] in (2, 8) and chosen[1] == 0


def test_replay_buffer_overwrites_the_oldest():
    buffer = ReplayBuffer(3, agents=1, observation=2, actions=2)
    for k in range(5):
        buffer.add(np.full((1, 2), k), np.ones((1, 2)), [0], float(k), np.zeros((1, 2)), np.ones((1, 2)), 0.0)
    assert buffer.size == 3 and sorted(buffer.rewards.tolist()) == [2.0, 3.0, 4.0]


def test_maddpg_trains_checkpoints_resumes_and_evaluates(tmp_path):
    cases = load_cases("airport-train")[:2]
    settings = MADDPGSettings(steps=1500, num_envs=2, warmup=500, update_every=100, batch=64, log_every=500, seed=2)
    first = train_maddpg(settings, cases, tmp_path, progress_bar=False)
    data = torch.load(first, weights_only=True)
    assert data["settings"]["algo"] == "maddpg" and data["layout"]["agents"] == 2 and data["layout"]["actions"] == 9
    longer = MADDPGSettings(steps=2500, num_envs=2, warmup=500, update_every=100, batch=64, log_every=500, seed=2)
    resumed = train_maddpg(longer, cases, tmp_path, resume=True, progress_bar=False)
    assert read(resumed)["progress"]["ticks"] >= 2500 and latest_checkpoint(tmp_path) == resumed
    result = evaluate("maddpg", cases, checkpoint=str(resumed))
    assert len(result.rows) == 2 and result.cases[0]["mode"] == "grid"
    with pytest.raises(ValueError, match="no such checkpoint"):
        evaluate("maddpg", cases, checkpoint=str(tmp_path / "missing.pt"))
    foreign = dict(data, settings=dict(data["settings"], algo="mappohr"))
    torch.save(foreign, tmp_path / "foreign.pt")
    with pytest.raises(ValueError, match="a mappohr checkpoint, not maddpg"):
        evaluate("maddpg", cases, checkpoint=str(tmp_path / "foreign.pt"))


def test_compare_trains_every_variant_and_draws_the_figure(tmp_path, capsys):
    out = tmp_path / "cmp"
    assert main(["compare", "--algos", "mappohr,maddpg", "--steps", "1500", "--seeds", "2", "--out", str(out),
                 "--test-cases", "airport-examples"]) == 0
    printed = capsys.readouterr().out
    assert "| mappohr |" in printed and "| maddpg |" in printed and "| dstar |" in printed
    table = json.loads((out / "comparison.json").read_text())
    assert set(table["rows"]) == {"mappohr", "maddpg", "dstar", "rules", "random"}
    assert len(table["rows"]["mappohr"]["per_seed"]) == 2
    assert Image.open(out / "comparison.png").size == (1600, 450)
    for run in ("mappohr-0", "mappohr-1", "maddpg-0", "maddpg-1"):
        assert (out / run / "done.json").exists()
    assert main(["compare", "--algos", "mappohr,nope", "--steps", "10", "--out", str(out)]) == 2
