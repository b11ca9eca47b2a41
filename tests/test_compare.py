"""MADDPG and the learning comparison: its resume, its table of one run per row."""

import json

import numpy as np
import pytest
import torch
from PIL import Image

from conftest import differences

from mappohr import load_cases
from mappohr.cli import main
from mappohr.compare import comparison_table, markdown, median_run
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


@pytest.mark.slow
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


@pytest.mark.slow
def test_compare_trains_every_variant_and_draws_the_figure(tmp_path, capsys):
    out = tmp_path / "cmp"
    # In this process (--workers 1): the pool that benchmark and compare share is tested by benchmark's tests.
    argv = ["compare", "--algos", "mappohr,maddpg", "--steps", "1500", "--seeds", "2", "--out", str(out),
            "--test-cases", "airport-examples", "--workers", "1"]
    assert main(argv) == 0
    printed = capsys.readouterr().out
    table = json.loads((out / "comparison.json").read_text())
    assert (out / "comparison.md").read_text() == markdown(table) and markdown(table) in printed
    assert list(table["rows"]) == ["mappohr", "maddpg", "dstar", "rules", "random"]
    for name, row in table["rows"].items():
        assert row["added"] + row["planning"] + row["waiting"] == pytest.approx(row["total"]), name
        assert row["cases"] == 2
    # A learner's row is the run of its lower-middle seed by Total, figures and all.
    for algo in ("mappohr", "maddpg"):
        row = table["rows"][algo]
        assert [r["seed"] for r in row["per_seed"]] == [0, 1]
        chosen = next(r for r in row["per_seed"] if r["seed"] == row["seed"])
        assert {k: row[k] for k in chosen} == chosen
        assert chosen["total"] == min(r["total"] for r in row["per_seed"])
        # ... and that seed's checkpoint, evaluated again, gives its figures (Planning is wall time).
        checkpoint = json.loads((out / f"{algo}-{row['seed']}" / "done.json").read_text())["checkpoint"]
        again = evaluate(algo, "airport-examples", checkpoint=checkpoint)
        assert (again.successes, sum(r.added for r in again.rows), sum(r.waiting for r in again.rows)) == \
            (row["success"], pytest.approx(row["added"]), row["waiting"])
    dstar = evaluate("dstar", "airport-examples")
    assert table["rows"]["dstar"]["seed"] is None and table["rows"]["dstar"]["success"] == dstar.successes == 2
    assert table["rows"]["dstar"]["waiting"] == sum(r.waiting for r in dstar.rows)
    assert "| dstar | - | 2/2 |" in printed
    assert Image.open(out / "comparison.png").size == (1600, 450)
    # Finished runs are reused: the same checkpoints, no training (one of them, to keep it short).
    checkpoints = {p: p.stat().st_mtime_ns for p in out.glob("*/checkpoint-*.pt")}
    assert len(checkpoints) == 4
    assert main(["compare", "--algos", "maddpg", "--steps", "1500", "--seeds", "1", "--out", str(out),
                 "--test-cases", "airport-examples", "--workers", "1"]) == 0
    assert {p: p.stat().st_mtime_ns for p in out.glob("*/checkpoint-*.pt")} == checkpoints
    again = json.loads((out / "comparison.json").read_text())["rows"]["maddpg"]
    first = table["rows"]["maddpg"]["per_seed"][0]
    assert (again["seed"], again["success"], again["added"], again["waiting"]) == \
        (0, first["success"], pytest.approx(first["added"]), first["waiting"])  # seed 0's checkpoint, played again
    assert main(["compare", "--algos", "mappohr,nope", "--steps", "10", "--out", str(out)]) == 2


# Per-seed figures where each column's median comes from another seed than the median Total.
RUNS = [
    {"seed": 0, "cases": 10, "success": 5, "added": 10.0, "planning": 1.0, "waiting": 100.0, "total": 111.0},
    {"seed": 1, "cases": 10, "success": 9, "added": 30.0, "planning": 0.5, "waiting": 20.0, "total": 50.5},
    {"seed": 2, "cases": 10, "success": 7, "added": 20.0, "planning": 2.0, "waiting": 60.0, "total": 82.0},
]


def test_a_row_is_one_run_the_seed_of_median_total():
    baseline = {"seed": None, "cases": 10, "success": 10, "added": 4.0, "planning": 0.25, "waiting": 6.0, "total": 10.25}
    table = comparison_table({"mappohr": RUNS}, {"dstar": baseline}, steps=100)
    row = table["rows"]["mappohr"]
    assert row["seed"] == 2 and row["success"] == 7 and row["total"] == 82.0
    assert (row["added"], row["planning"], row["waiting"]) == (20.0, 2.0, 60.0)
    assert row["per_seed"] == RUNS and table["steps"] == 100
    assert table["rows"]["dstar"] == {**baseline, "seed": None}
    for name, r in table["rows"].items():
        assert r["added"] + r["planning"] + r["waiting"] == pytest.approx(r["total"]), name
    lines = markdown(table).splitlines()
    assert lines[0] == "| planner | seed | success | Added | Planning | Waiting | Total |"
    assert lines[2] == "| mappohr | 2 | 7/10 | 20.00 | 2.00 | 60 | 82.00 |"
    assert lines[3] == "| dstar | - | 10/10 | 4.00 | 0.25 | 6 | 10.25 |"
    for line in lines[2:4]:  # the printed figures add up too, to their rounding
        added, planning, waiting, total = (float(x) for x in line.strip("|").split("|")[3:])
        assert added + planning + waiting == pytest.approx(total, abs=0.02)


def test_of_an_even_count_of_seeds_the_lower_middle_run_is_taken():
    four = RUNS + [{**RUNS[0], "seed": 3, "total": 60.0}]
    assert median_run(four)["seed"] == 3  # Totals 50.5, 60, 82, 111: the lower middle is 60
    assert median_run(four[:2])["seed"] == 1
    tied = [{**RUNS[0], "seed": s, "total": 5.0} for s in (4, 1, 3)]
    assert median_run(tied)["seed"] == 3, "a tie in Total goes by seed"
    with pytest.raises(ValueError, match="no runs"):
        median_run([])

SHORT = MADDPGSettings(steps=1000, num_envs=2, warmup=300, update_every=100, batch=32, log_every=500, seed=2)


@pytest.fixture(scope="module")
def maddpg_run(tmp_path_factory):
    """A short MADDPG run that has learned (updates, optimiser steps) and saved its last checkpoint."""
    out = tmp_path_factory.mktemp("maddpg")
    checkpoint = train_maddpg(SHORT, load_cases("airport-train")[:2], out, progress_bar=False)
    return out, read(checkpoint)


def test_maddpg_resume_restores_every_weight_optimiser_counter_and_random_state(maddpg_run, tmp_path):
    """What a resume can restore it restores exactly. A learner made with another seed (other
    weights, other generators, another global torch state) takes the checkpoint and, saved at
    once, gives the same file back but for its settings. The replay buffer and the episodes in
    progress are not saved: a resumed run is not tick for tick the uninterrupted one (see
    maddpg's docstring), so continuation is not what is tested here."""
    from dataclasses import replace

    from mappohr.env import make_env
    from mappohr.learn.checkpoint import policy_layout, save_checkpoint
    from mappohr.learn.maddpg import restore

    out, original = maddpg_run
    assert original["progress"]["updates"] > 0 and original["actor_optimizers"][0]["state"], "it has learned"
    other = replace(SHORT, seed=7)
    env = make_env(load_cases("airport-train")[:2], **other.env_settings())
    torch.manual_seed(other.seed)
    learner = MADDPG(other, 2, env.observation_space(env.possible_agents[0])["observation"].shape[0], env.n_actions)
    assert differences(learner.state()["actors"], original["actors"]), "another seed, other weights"
    counters, rng, generator = restore(out, learner, policy_layout(env, other), other, resume=True)
    assert torch.equal(torch.get_rng_state(), original["random"]["torch_global"])
    again = read(save_checkpoint(tmp_path, learner.state(), other, policy_layout(env, other), counters, rng, generator))
    assert differences(original, again) == ["/settings/seed"]
    assert set(original) >= {"actors", "critics", "target_actors", "target_critics", "actor_optimizers",
                             "critic_optimizers", "progress", "random", "layout", "versions"}
    assert set(original["random"]) == {"numpy", "torch", "torch_global"}


def test_a_resumed_maddpg_learns_again_only_once_its_buffer_refills(maddpg_run, tmp_path):
    from dataclasses import replace
    import shutil

    out, original = maddpg_run
    run = shutil.copytree(out, tmp_path / "run")
    cases = load_cases("airport-train")[:2]
    # 200 new transitions, fewer than the 300 of warmup: no update from a nearly empty buffer.
    short = read(train_maddpg(replace(SHORT, steps=1200), cases, run, resume=True, progress_bar=False))
    assert short["progress"]["ticks"] == 1200 and short["progress"]["updates"] == original["progress"]["updates"]
    # Resumed again (a new empty buffer), it holds 300 at tick 1500: rounds at 1500 and 1600.
    longer = read(train_maddpg(replace(SHORT, steps=1600), cases, run, resume=True, progress_bar=False))
    assert longer["progress"]["updates"] == short["progress"]["updates"] + 2 * SHORT.updates_per_round
