"""The learner: semi-Markov returns and GAE by hand, masks, critic inputs, checkpoints, a real signal."""

import csv
import subprocess
import sys
from dataclasses import replace
from importlib import resources
from pathlib import Path

import numpy as np
import pytest
import torch

from mappohr import load_cases
from mappohr.learn.checkpoint import latest_checkpoint, read
from mappohr.learn.layout import check_layout
from mappohr.learn.config import TrainSettings
from mappohr.learn.mappo import EnvSlot, Learner, Progress, Sample, advantages, chunked, collect, critic_inputs, train
from mappohr.learn.networks import masked_logits
from mappohr.env import make_env

from conftest import differences


def sample(value, reward=0.0, discount=1.0, last=False, bootstrap=0.0):
    zeros = np.zeros(3, np.float32)
    return Sample(zeros, zeros, np.ones(4, np.float32), 0, 0.0, value, zeros, zeros, reward, discount, last, bootstrap)


def test_gae_with_semi_markov_discounts_by_hand():
    gamma, lam = 0.9, 0.8
    # Two decisions: the first lasted 2 ticks (rewards 1, 2), the second 1 tick (reward 3),
    # then truncation with a bootstrap value of 5.
    first = sample(value=4.0, reward=1 + gamma * 2, discount=gamma ** 2)
    second = sample(value=6.0, reward=3.0, discount=gamma, last=True, bootstrap=5.0)
    adv, ret = advantages([first, second], lam)
    delta2 = 3.0 + gamma * 5.0 - 6.0
    delta1 = (1 + gamma * 2) + gamma ** 2 * 6.0 - 4.0
    assert adv[1] == pytest.approx(delta2)
    assert adv[0] == pytest.approx(delta1 + gamma ** 2 * lam * delta2)
    assert ret.tolist() == pytest.approx([adv[0] + 4.0, adv[1] + 6.0])
    terminal = sample(value=2.0, reward=1.0, discount=gamma, last=True, bootstrap=0.0)
    assert advantages([terminal], lam)[0][0] == pytest.approx(1.0 - 2.0)


def test_rewards_accumulate_with_gamma_between_decisions():
    settings = TrainSettings(num_envs=1, ticks_per_update=1, seed=3)
    env = make_env(load_cases("airport-train"), **settings.env_settings())
    slot = EnvSlot(env)
    learner = Learner.build(settings, 71, env.critic_size, 4)
    rewards, decisions = [], []
    reset, step = env.reset, env.step

    def recording_reset(**kwargs):
        observations, infos = reset(**kwargs)
        decisions.append([infos[a]["decision"] for a in env.possible_agents])
        return observations, infos

    def recording_step(actions):
        result = step(actions)
        rewards.append(next(iter(result[1].values())))
        decisions.append([result[4][a]["decision"] for a in env.possible_agents])
        return result
    env.reset, env.step = recording_reset, recording_step
    sequences, episodes = collect([slot], learner, settings, np.random.default_rng(0), Progress(),
                                  torch.Generator().manual_seed(0))
    assert len(episodes) == 1 and sequences
    gamma = settings.gamma
    for i in range(2):
        ticks = [t for t, d in enumerate(decisions[:len(rewards)]) if d[i]]
        seq = slot.sequences[i]
        assert len(seq) == len(ticks)
        for k, (s, t) in enumerate(zip(seq, ticks)):
            until = ticks[k + 1] if k + 1 < len(ticks) else len(rewards)
            assert s.reward == pytest.approx(sum(gamma ** (u - t) * rewards[u] for u in range(t, until)), rel=1e-6)
            assert s.discount == pytest.approx(gamma ** (until - t))
            assert s.last == (k == len(ticks) - 1)


def test_masked_actions_are_never_sampled():
    settings = TrainSettings(algo="mappoh", num_envs=2, ticks_per_update=600, seed=1)
    slots = [EnvSlot(make_env(load_cases("airport-train"), **settings.env_settings())) for _ in range(2)]
    learner = Learner.build(settings, 71, slots[0].env.critic_size, 4)
    sequences, _ = collect(slots, learner, settings, np.random.default_rng(1), Progress(), torch.Generator().manual_seed(1))
    samples = [s for seq in sequences for s in seq]
    assert len(samples) > 100
    assert all(s.mask[s.action] == 1 for s in samples)
    assert all(s.mask.sum() >= 2 for s in samples), "samples only at decisions"
    probabilities = torch.softmax(masked_logits(torch.zeros(1, 4), torch.tensor([[1.0, 0.0, 1.0, 0.0]])), -1)
    assert probabilities[0, 1] == 0 and probabilities[0, 3] == 0


def test_critic_inputs_centralized_or_own():
    env = make_env(load_cases("airport-train")[:1])
    env.reset(seed=0)
    slot = EnvSlot(env)
    central, own = critic_inputs(slot, TrainSettings()), critic_inputs(slot, TrainSettings(algo="ppohr"))
    assert central.shape == (2, 145) and own.shape == (2, 71)
    assert np.array_equal(own[1], env.vectors[1]) and np.array_equal(central[1][:71], env.vectors[1])


def test_chunks_hold_whole_sequences_with_padding_masked():
    settings = TrainSettings(chunk_length=4)
    sequences = [[sample(float(i)) for i in range(6)], [sample(1.0, last=True)]]
    sequences[0][-1].last = True
    batch = chunked(sequences, settings)
    assert batch["obs"].shape[:2] == (3, 4)
    assert batch["valid"].sum() == 7 and batch["valid"][1].tolist() == [1, 1, 0, 0]


@pytest.mark.slow
def test_checkpoints_round_trip_and_resume(tmp_path):
    cases = load_cases("airport-train")[:3]
    settings = TrainSettings(steps=2500, num_envs=2, ticks_per_update=1000, seed=5, save_every=1)
    first = train(settings, cases, tmp_path, progress_bar=False)
    assert first.name.startswith("checkpoint-") and len(first.stem.split("-")[1]) == 10
    data = torch.load(first, weights_only=True)
    assert {"actor", "critic", "value_norm", "settings", "layout", "progress", "versions"} <= set(data)
    assert data["layout"]["observation"] == 71 and data["settings"]["seed"] == 5
    ticks = data["progress"]["ticks"]
    longer = TrainSettings(steps=ticks + 1500, num_envs=2, ticks_per_update=1000, seed=5, save_every=1)
    resumed = train(longer, cases, tmp_path, resume=True, progress_bar=False)
    assert read(resumed)["progress"]["ticks"] > ticks and latest_checkpoint(tmp_path) == resumed
    rows = list(csv.DictReader(open(tmp_path / "log.csv")))
    assert [int(r["ticks"]) for r in rows] == sorted(int(r["ticks"]) for r in rows) and len(rows) >= 4
    assert list(rows[0])[:5] == ["ticks", "decisions", "episodes", "return", "success"]
    assert (tmp_path / "tensorboard").is_dir()


def test_a_resumed_mappo_run_is_the_uninterrupted_one(tmp_path, monkeypatch):
    """MAPPO collects whole episodes for each update and saves between updates, so a run stopped
    by a signal and resumed from its checkpoint continues tick for tick: the same file as one run
    straight through. (A run ended by a smaller --steps is not: its last update is cut at exactly
    that many ticks.)"""
    import os
    import signal

    from mappohr.learn.runlog import Interrupted, RunLog

    cases = load_cases("airport-train")[:2]
    settings = TrainSettings(steps=1200, num_envs=2, ticks_per_update=500, save_every=1, seed=3)
    straight = read(train(settings, cases, tmp_path / "straight", progress_bar=False))
    write = RunLog.write

    def write_then_signal(log, row):  # SIGTERM after the first update: the run saves and stops
        write(log, row)
        os.kill(os.getpid(), signal.SIGTERM)
    monkeypatch.setattr(RunLog, "write", write_then_signal)
    with pytest.raises(Interrupted, match="stopped by SIGTERM at tick"):
        train(settings, cases, tmp_path / "resumed", progress_bar=False)
    monkeypatch.setattr(RunLog, "write", write)
    halfway = read(latest_checkpoint(tmp_path / "resumed"))
    assert 500 <= halfway["progress"]["ticks"] < straight["progress"]["ticks"] == 1200
    torch.manual_seed(123)  # what the resumed process did before must not matter
    resumed = read(train(settings, cases, tmp_path / "resumed", resume=True, progress_bar=False))
    assert resumed["progress"]["updates"] == straight["progress"]["updates"] >= 2
    assert differences(straight, resumed) == []


def test_a_checkpoint_that_does_not_fit_says_what_differs():
    with pytest.raises(ValueError, match="observation: checkpoint 71, environment 76; actions: checkpoint 4"):
        check_layout({"observation": 71, "actions": 4, "mode": "guided", "k_nearest": 1, "lookahead": 20},
                     {"observation": 76, "actions": 9, "mode": "grid", "k_nearest": 1, "lookahead": 20}, "x.pt")


def test_the_agent_count_is_checked_where_it_matters(tmp_path):
    from mappohr.cases import generate_cases
    from mappohr.evaluate import evaluate
    from mappohr import load_map

    two = load_cases("airport-train")[:2]
    four = generate_cases(load_map("airport"), 4, 1, 0.0, seed=3)
    settings = TrainSettings(steps=0, num_envs=1)
    checkpoint = train(settings, two, tmp_path / "run", progress_bar=False)
    assert read(checkpoint)["layout"]["agents"] == 2
    with pytest.raises(ValueError, match="agents: checkpoint 2, environment 4"):
        train(replace(settings, steps=1000), four, tmp_path / "run", resume=True, progress_bar=False)
    result = evaluate("mappohr", four, checkpoint=str(checkpoint))
    assert len(result.rows) == 1, "the shared actor plays any number of agents"


def test_training_runs_are_reproducible_by_seed(tmp_path):
    cases = load_cases("airport-train")[:2]
    settings = TrainSettings(steps=1200, num_envs=2, ticks_per_update=600, seed=9)
    a = read(train(settings, cases, tmp_path / "a", progress_bar=False))
    b = read(train(settings, cases, tmp_path / "b", progress_bar=False))
    assert all(torch.equal(a["actor"][k], b["actor"][k]) for k in a["actor"])


@pytest.mark.slow
def test_a_short_training_learns_to_give_way(tmp_path):
    """Two agents meet at a crossing of one-lane corridors: one has to wait. MAPPOH (no rule mask)
    starts near-uniform and fails most episodes; a few thousand ticks later it solves nearly all."""
    from mappohr import Footprint, GridMap
    from mappohr.evaluate import evaluate
    from mappohr.scenario import AgentSpec, Scenario

    grid = np.ones((13, 13), bool)
    grid[5:8, :] = grid[:, 5:8] = False
    case = Scenario("crossing", GridMap(grid), (AgentSpec((2, 6), (11, 6)), AgentSpec((6, 1), (6, 11))),
                    Footprint.preset("point"), 1.0, 8)
    settings = TrainSettings(algo="mappoh", steps=10_000, num_envs=4, ticks_per_update=1000, seed=0)
    checkpoint = train(settings, [case], tmp_path, progress_bar=False)
    success = [float(r["success"]) for r in csv.DictReader(open(tmp_path / "log.csv"))]
    assert success[0] <= 0.6, "the untrained policy fails most episodes"
    assert np.mean(success[-3:]) >= 0.9, success
    assert evaluate("mappoh", [case], checkpoint=str(checkpoint)).successes == 1, "greedy, it gives way"
    assert evaluate("random", [case]).successes == 0


@pytest.mark.slow
def test_train_cli_and_learned_controllers(tmp_path, capsys):
    from mappohr.cli import main
    from mappohr.evaluate import evaluate

    out = tmp_path / "run"
    assert main(["train", "--algo", "ppohr", "--cases", "airport-examples", "--steps", "800", "--num-envs", "2",
                 "--seed", "1", "--entropy", "0", "--anneal", "--out", str(out), "--quiet"]) == 0
    checkpoint = latest_checkpoint(out)
    assert f"wrote {checkpoint}" in capsys.readouterr().out
    assert read(checkpoint)["settings"]["entropy"] == 0 and read(checkpoint)["settings"]["anneal"] is True
    result = evaluate("ppohr", "airport-examples", checkpoint=str(checkpoint))
    assert len(result.rows) == 2 and result.rows[0].controller == "ppohr"
    with pytest.raises(ValueError, match="a ppohr checkpoint, not mappohr"):
        evaluate("mappohr", "airport-examples", checkpoint=str(checkpoint))
    assert main(["evaluate", "--controller", "mappoh", "--cases", "airport-examples",
                 "--checkpoint", str(tmp_path / "none.pt")]) == 2
    assert "no such checkpoint" in capsys.readouterr().err
    assert main(["train", "--cases", "airport-test", "--out", str(tmp_path / "x")]) == 2
    assert "test suite" in capsys.readouterr().err

    # The failure tally of tools/ reads such runs and skips what it cannot evaluate.
    (tmp_path / "empty").mkdir()
    tool = Path(__file__).parents[1] / "tools" / "failures_by_case.py"
    examples = resources.files("mappohr") / "data" / "suites" / "airport-examples"
    done = subprocess.run([sys.executable, str(tool), str(out), str(tmp_path / "empty"), "--cases", str(examples)],
                          capture_output=True, text=True, check=True).stdout.splitlines()
    failed = [row.case for row in result.rows if not row.success]
    assert done[0] == f"{out}: {result.successes}/2, failed " + (" ".join(f"airport-examples/{c}" for c in failed) or "none")
    assert done[1] == f"{tmp_path / 'empty'}: skipped, not finished" and done[2].startswith("policies evaluated: 1;")


@pytest.mark.slow
def test_sampled_evaluation_is_seeded_allowed_and_named(tmp_path, capsys):
    from mappohr.cli import main
    from mappohr.evaluate import evaluate
    from mappohr.validate import validate_file

    actions = lambda result: [[a["actions"] for a in case["agents"]] for case in result.cases]
    greedy = evaluate("mappohr", "airport-test")
    first, again = evaluate("mappohr", "airport-test", seed=0, sample=True), evaluate("mappohr", "airport-test", seed=0,
                                                                                      sample=True)
    other = evaluate("mappohr", "airport-test", seed=1, sample=True)
    assert first.controller == "mappohr-sampled" and actions(first) == actions(again)
    assert actions(other) != actions(first) and actions(first) != actions(greedy)
    by_name = evaluate("mappohr-sampled", "airport-test", seed=0)  # the name says it (benchmark's way)
    assert by_name.controller == "mappohr-sampled" and actions(by_name) == actions(first)
    with pytest.raises(ValueError, match="unknown controller 'dstar-sampled'"):
        evaluate("dstar-sampled", "airport-test")
    # The independent checker finds every move valid, no collision and every claimed success true.
    first.write(tmp_path)
    assert all(not report.problems for report in validate_file(tmp_path / "trajectories.json"))
    assert main(["evaluate", "--controller", "dstar", "--cases", "airport-examples", "--sample"]) == 2
    assert "takes no --sample" in capsys.readouterr().err


@pytest.mark.slow
def test_demo_runs_from_any_folder_with_the_shipped_policy(tmp_path, monkeypatch, capsys):
    """The demo in this process, with its drawing recorded rather than done: test_plots.py draws
    case pictures and animations and checks them, and CI's first command runs the demo as a
    user does, pictures and all; drawing took two thirds of this test's time."""
    from mappohr import plots
    from mappohr.cli import main
    from mappohr.control.learned import shipped_policy

    assert shipped_policy("mappohr").exists(), "the package ships a MAPPOHR policy"
    drawn, animated = [], []
    monkeypatch.setattr(plots, "plot_trajectories", lambda path, out, **_: drawn.append((Path(path), Path(out))))
    monkeypatch.setattr(plots, "animate_case",
                        lambda case, base, out, **_: animated.append((case["name"], Path(base), Path(out))) or out)
    monkeypatch.chdir(tmp_path)
    assert main(["demo", "--out", "demo", "--workers", "1"]) == 0  # two processes: the README's first command
    out = capsys.readouterr().out
    assert "D* Lite on airport-test" in out and "MAPPOHR (shipped policy) on airport-test" in out
    assert "Summary" in out and out.count("Mean") == 2
    folders = {name: Path("demo", name) for name in ("dstar", "mappohr")}
    assert drawn == [(folder / "trajectories.json", folder / "plots") for folder in folders.values()]
    totals = {}
    for name, folder in folders.items():
        with open(folder / "results.csv") as f:
            totals[name] = {r["case"]: float(r["total"]) for r in csv.DictReader(f)}
    widest = max(totals["dstar"], key=lambda case: abs(totals["dstar"][case] - totals["mappohr"][case]))
    assert animated == [(widest, folders["mappohr"], folders["mappohr"] / f"{widest}.gif")]
    assert f"{folders['mappohr'] / widest}.gif" in out
    from mappohr.validate import validate_file
    for name in ("dstar", "mappohr"):
        reports = validate_file(tmp_path / "demo" / name / "trajectories.json")
        assert not any(r.refuted for r in reports), "every claimed success is confirmed by exact geometry"
    # The README's figures: Added and Waiting repeat exactly; Planning is measured time (a few ms).
    readme = {"dstar": (408.91, 46), "mappohr": (288.38, 89)}
    for name, (added, waiting) in readme.items():
        with open(tmp_path / "demo" / name / "results.csv") as f:
            rows = list(csv.DictReader(f))
        assert sum(int(r["success"]) for r in rows) == 10
        assert sum(float(r["added"]) for r in rows) == pytest.approx(added, abs=0.01)
        assert sum(float(r["waiting"]) for r in rows) == waiting
        planning = sum(float(r["planning"]) for r in rows)
        assert sum(float(r["total"]) for r in rows) == pytest.approx(added + waiting + planning, abs=0.01)
        assert planning < 1.0
