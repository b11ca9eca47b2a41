"""Demonstrations: the rows replay the expert's episodes exactly (the same observations tick by
tick, the same trajectories as the expert's own run), survive a round trip through the file,
and a file that is not one fails in one line."""

import numpy as np
import pytest

from mappohr import load_cases, make_env
from mappohr.control import make_controller
from mappohr.demonstrations import Demonstrations, record_demonstrations
from mappohr.errors import InputError
from mappohr.evaluate import run_case


@pytest.fixture(scope="module")
def recorded():
    cases = load_cases("airport-4")[:2]
    return cases, record_demonstrations(cases, "pibt-pp", "mappo", seed=3)


def test_the_rows_replay_the_expert_s_episodes(recorded):
    cases, demos = recorded
    settings = demos.meta["environment"]
    for e, case in enumerate(cases):
        rows = demos.episodes == e
        env = make_env([case], **settings)
        observations, _ = env.reset(seed=3 + e)
        for t in np.unique(demos.ticks[rows]):
            now = rows & (demos.ticks == t)
            names = [env.possible_agents[i] for i in demos.agents[now]]
            assert sorted(names) == sorted(env.agents), f"every agent still moving has its row at tick {t}"
            assert np.array_equal(np.stack([observations[a]["observation"] for a in names]), demos.observations[now])
            assert np.array_equal(np.stack([observations[a]["action_mask"] for a in names]), demos.masks[now])
            observations, *_ = env.step(dict(zip(names, demos.actions[now].tolist())))
        assert not env.agents, "the episode ends with the rows"
        expert = run_case(make_controller("pibt-pp"), case, 3 + e)
        replayed = [[list(state) for state in a.states] for a in env.world.records]
        assert [[list(state) for state in a["states"]] for a in expert.record["agents"]] == replayed
        assert demos.meta["cases"][e]["solved"] == expert.metrics.success
    assert demos.meta["layout"]["observation"] == demos.observations.shape[1]
    assert demos.meta["layout"]["actions"] == demos.masks.shape[1] and demos.meta["layout"]["mode"] == "grid"


def test_a_file_round_trips_and_a_bad_one_fails_in_one_line(recorded, tmp_path):
    _, demos = recorded
    path = demos.save(tmp_path / "demos.npz")
    again = Demonstrations.load(path)
    assert again.meta == demos.meta
    for name in ("observations", "masks", "actions", "episodes", "agents", "ticks"):
        assert np.array_equal(getattr(again, name), getattr(demos, name)) and getattr(again, name).dtype == \
            getattr(demos, name).dtype
    (tmp_path / "bad.npz").write_text("not a zip")
    with pytest.raises(InputError) as err:
        Demonstrations.load(tmp_path / "bad.npz")
    assert len(err.value.problems) == 1 and "bad.npz" in err.value.problems[0]


def test_an_expert_that_acts_in_another_mode_is_refused():
    with pytest.raises(ValueError, match="the expert must act in the learner's actions"):
        record_demonstrations(load_cases("airport-4")[:1], "dstar", "mappo")


@pytest.mark.slow
def test_the_commands_write_the_file_refuse_a_test_suite_and_clone_it(tmp_path, capsys):
    from mappohr.cli import main

    out = tmp_path / "demos.npz"
    assert main(["demonstrations", "--cases", "airport-examples", "--out", str(out), "--seed", "1"]) == 0
    assert f"wrote {out}" in capsys.readouterr().out
    demos = Demonstrations.load(out)
    assert demos.meta["expert"] == "pibt-pp" and len(demos.meta["cases"]) == len(load_cases("airport-examples"))
    assert main(["demonstrations", "--cases", "airport-test", "--out", str(tmp_path / "no.npz")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "airport-test" in err and "test suite" in err
    assert not (tmp_path / "no.npz").exists()
    assert main(["clone", "--demonstrations", str(out), "--epochs", "2", "--hidden", "16", "--out",
                 str(tmp_path / "clone")]) == 0
    printed = capsys.readouterr().out
    assert "epoch 2: loss" in printed and "wrote " in printed and list((tmp_path / "clone").glob("checkpoint-*.pt"))
    (tmp_path / "bad.npz").write_bytes(b"no")
    assert main(["clone", "--demonstrations", str(tmp_path / "bad.npz"), "--out", str(tmp_path / "c2")]) == 2
    assert capsys.readouterr().err.count("\n") == 1


def test_cases_whose_observations_differ_are_refused():
    from dataclasses import replace

    case = load_cases("airport-4")[0]
    with pytest.raises(ValueError, match="not the first case's"):
        record_demonstrations([case, replace(case, name="four-way", connectivity=4)], "pibt-pp", "mappo")
