"""MAPPOHR for any number of agents (``mappohr-n``): a pooled critic input of one size for any
N and any order of the others, training across agent counts, and its checkpoint played at
counts it never trained on."""

import itertools

import numpy as np
import pytest

from mappohr import load_cases, make_env
from mappohr.cli import main
from mappohr.env.observation import pooled_critic_inputs
from mappohr.evaluate import evaluate
from mappohr.learn.checkpoint import read
from mappohr.learn.config import SettingError, TrainSettings, env_settings
from mappohr.learn.mappo import EnvSlot, critic_inputs, train, training_envs


def test_pooled_critic_inputs_are_own_mean_and_max_of_the_others():
    rng = np.random.default_rng(0)
    for count in (1, 2, 3, 7):
        vectors = rng.integers(-3, 4, (count, 5)).astype(np.float32)  # ties in the maximum included
        pooled = pooled_critic_inputs(vectors)
        assert pooled.shape == (count, 15) and pooled.dtype == np.float32
        for i in range(count):
            others = np.delete(vectors, i, axis=0)
            want = np.concatenate([vectors[i], others.mean(axis=0) if len(others) else np.zeros(5),
                                   others.max(axis=0) if len(others) else np.zeros(5)])
            np.testing.assert_allclose(pooled[i], want, rtol=1e-6)
    vectors = rng.random((4, 6)).astype(np.float32)
    for order in itertools.permutations(range(1, 4)):  # the others in any order: the same input for agent 0
        np.testing.assert_allclose(pooled_critic_inputs(vectors[[0, *order]])[0], pooled_critic_inputs(vectors)[0],
                                   rtol=1e-6)


def test_mappohr_n_sees_the_same_sizes_at_every_agent_count():
    settings = TrainSettings(algo="mappohr-n")
    sizes = set()
    for suite in ("airport-train", "airport-4-train", "lax-16"):
        env = make_env(load_cases(suite)[:1], **env_settings("mappohr-n"))
        env.reset(seed=0)
        inputs = critic_inputs(EnvSlot(env), settings)
        sizes.add((env.layout.size, inputs.shape[1]))
        assert inputs.shape[0] == len(env.possible_agents)
    assert sizes == {(101, 303)}


@pytest.mark.slow
def test_training_across_agent_counts(tmp_path):
    cases = load_cases("airport-train")[:2] + load_cases("airport-4-train")[:2]
    settings = TrainSettings(algo="mappohr-n", steps=1500, num_envs=2, ticks_per_update=500, seed=1)
    envs = training_envs(cases, settings)
    assert [len(env.possible_agents) for env in envs] == [2, 4], "one environment per agent count in turn"
    checkpoint = train(settings, cases, tmp_path / "run", progress_bar=False)
    data = read(checkpoint)
    assert data["layout"]["agents"] == "any" and data["layout"]["features"] == "scale"
    assert data["layout"]["k_nearest"] == 4 and data["critic"]["mlp.0.weight"].shape[1] == 303
    resumed = train(TrainSettings(algo="mappohr-n", steps=2500, num_envs=2, ticks_per_update=500, seed=1), cases,
                    tmp_path / "run", resume=True, progress_bar=False)
    assert read(resumed)["progress"]["ticks"] >= 2500
    for suite in ("airport-test", "lax-8"):  # agent counts it trained on and one it never saw
        result = evaluate("mappohr-n", load_cases(suite)[:2], checkpoint=str(resumed))
        assert len(result.rows) == 2
    with pytest.raises(ValueError, match="a mappohr-n checkpoint, not mappohr"):
        evaluate("mappohr", load_cases("airport-test")[:1], checkpoint=str(resumed))


def test_a_critic_of_one_agent_count_refuses_several(tmp_path, capsys):
    cases = load_cases("airport-train")[:1] + load_cases("airport-4-train")[:1]
    with pytest.raises(SettingError, match="train mappohr-n across agent counts"):
        training_envs(cases, TrainSettings(algo="mappohr"))
    assert main(["train", "--algo", "mappohr", "--cases", "airport-train", "airport-4-train", "--steps", "100",
                 "--out", str(tmp_path / "run"), "--quiet"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "mappohr-n" in err and "Traceback" not in err


def _agreement(actor, sequences) -> float:
    """The share of the expert-labelled decisions where the greedy actor takes the expert's action."""
    import torch

    from mappohr.learn.networks import masked_logits

    labelled = [s for sequence in sequences for s in sequence if s.expert >= 0]
    with torch.no_grad():
        logits, _ = actor.step(torch.from_numpy(np.stack([s.obs for s in labelled])),
                               torch.from_numpy(np.stack([s.actor_h for s in labelled])))
        chosen = masked_logits(logits, torch.from_numpy(np.stack([s.mask for s in labelled]))).argmax(-1)
    return float((chosen.numpy() == np.array([s.expert for s in labelled])).mean())


@pytest.mark.slow
def test_dagger_labels_what_the_learner_visits_and_pulls_it_towards_the_expert(tmp_path):
    import torch

    from mappohr.control.classic import dstar_expert
    from mappohr.learn.checkpoint import read as read_checkpoint
    from mappohr.learn.mappo import Learner, Progress, collect
    from mappohr.learn.networks import RecurrentMLP

    cases = load_cases("airport-train")[:4]
    settings = TrainSettings(algo="mappohr-n", steps=12000, num_envs=2, ticks_per_update=1500, seed=0,
                             imitation=5.0, imitation_share=1.0, entropy=0.0)
    slots = [EnvSlot(env) for env in training_envs(cases, settings)]
    torch.manual_seed(0)
    learner = Learner.build(settings, 101, 303, 4)
    sequences, _ = collect(slots, learner, settings, np.random.default_rng(0), Progress(),
                           torch.Generator().manual_seed(0), expert=dstar_expert())
    samples = [s for sequence in sequences for s in sequence]
    assert sum(s.expert >= 0 for s in samples) > 0.5 * len(samples), "most decisions get the expert's label"
    assert all(s.mask[s.expert] for s in samples if s.expert >= 0), "a label is always an allowed action"
    before = _agreement(learner.actor, sequences)
    trained = RecurrentMLP(101, 4, settings.hidden)
    trained.load_state_dict(read_checkpoint(train(settings, cases, tmp_path / "run", progress_bar=False,
                                                            make_expert=dstar_expert))["actor"])
    after = _agreement(trained, sequences)
    assert after > before + 0.3 and after > 0.6, (before, after)  # here 0.0 before, 0.77 after


def test_the_experts_priority_is_a_setting_that_reaches_its_labels(tmp_path):
    import mappohr.learn.mappo as mappo
    from mappohr.control.classic import dstar_expert

    with pytest.raises(SettingError, match="expert_priority"):
        TrainSettings(algo="mappohr-n", expert_priority="age")
    settings = TrainSettings(algo="mappohr-n", num_envs=1, ticks_per_update=200, steps=200, imitation=1.0,
                             expert_priority="progress")
    with pytest.raises(SettingError, match="imitation needs an expert"):
        train(settings, load_cases("lax-8-train")[:1], tmp_path / "none", progress_bar=False)
    asked, labelled = [], []

    def make_expert(priority):
        asked.append(priority)
        expert = dstar_expert(priority)
        return lambda env: labelled.append(1) or expert(env)

    mappo.train(settings, load_cases("lax-8-train")[:1], tmp_path / "run", progress_bar=False, make_expert=make_expert)
    assert asked == ["progress"] and labelled, "the expert made for the setting's priority labels the states"


@pytest.mark.slow
def test_the_shipped_mappohr_n_plays_any_count_without_a_checkpoint(tmp_path):
    """``--controller mappohr-n`` needs no ``--checkpoint``: the package ships one policy for any
    number of aircraft, and what it does at 2 and at 8 is what the exact-geometry validator accepts."""
    from mappohr.learn.registry import shipped_policy
    from mappohr.validate import validate_case

    data = read(shipped_policy("mappohr-n"))
    assert data["layout"]["agents"] == "any" and data["layout"]["features"] == "scale"
    assert "critic" not in data and "actor_optimizer" not in data, "the shipped file holds only what plays it"
    for suite, count in (("airport-test", 2), ("lax-8", 8)):
        result = evaluate("mappohr-n", load_cases(suite)[:2])
        assert [len(record["agents"]) for record in result.cases] == [count, count]
        result.write(tmp_path / suite)
        for record in result.cases:
            report = validate_case(record, tmp_path / suite)
            assert not report.refuted, report
