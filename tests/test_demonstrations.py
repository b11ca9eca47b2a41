"""Demonstrations: the rows replay the expert's episodes exactly (the same observations tick by
tick, the same trajectories as the expert's own run), survive a round trip through the file,
and a file that is not one fails in one line; the states another controller reaches are its
own world at those ticks, and valid cases; ``solved_only`` keeps the solved episodes' rows."""

import numpy as np
import pytest

from mappohr import load_cases, make_env
from mappohr.control import make_controller
from mappohr.demonstrations import Demonstrations, combined, reached_states, record_demonstrations
from mappohr.errors import InputError
from mappohr.evaluate import run_case
from mappohr.scenario import placement_problems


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


def test_the_states_reached_are_the_controller_s_world_at_those_ticks():
    cases = load_cases("airport-4")[:2]
    controller = make_controller("pibt")
    states = reached_states(cases, controller, every=10, seed=5)
    for e, case in enumerate(cases):
        played = run_case(controller, case, 5 + e)
        mine = [s for s in states if s.name.startswith(f"{case.name}@")]
        ticks = [int(s.name.rsplit("@", 1)[1]) for s in mine]
        assert ticks == list(range(10, played.metrics.ticks, 10))[:len(ticks)] and len(ticks) >= 2, case.name
        at = [{t: (x, y, h) for t, x, y, h in agent["states"]} for agent in played.record["agents"]]
        for tick, state in zip(ticks, mine):
            assert [(*a.start, a.heading) for a in state.agents] == [where[tick] for where in at], (case.name, tick)
            assert [a.goal for a in state.agents] == [a.goal for a in case.agents] and not placement_problems(state)
    with pytest.raises(ValueError, match="every"):
        reached_states(cases, controller, every=0)


def test_solved_only_keeps_the_rows_of_the_solved_episodes(monkeypatch):
    import mappohr.demonstrations as demonstrations

    cases = load_cases("airport-4")[:3]
    everything = record_demonstrations(cases, "pibt-pp", "mappo")
    real = demonstrations.case_metrics
    calls = []

    def second_unsolved(world, name):  # as if the expert had failed on the second case
        metrics = real(world, name)
        calls.append(metrics)
        return type(metrics)(**{**metrics.__dict__, "success": False}) if len(calls) == 2 else metrics

    monkeypatch.setattr(demonstrations, "case_metrics", second_unsolved)
    kept = record_demonstrations(cases, "pibt-pp", "mappo", solved_only=True)
    assert [c["solved"] for c in kept.meta["cases"]] == [True, False, True] and kept.meta["solved_only"]
    rows = everything.episodes != 1
    assert np.array_equal(kept.episodes, everything.episodes[rows])
    assert np.array_equal(kept.observations, everything.observations[rows])
    assert np.array_equal(kept.actions, everything.actions[rows])


def test_files_combine_into_one_with_the_episodes_renumbered(recorded, tmp_path):
    cases, demos = recorded
    other = record_demonstrations(load_cases("airport-4")[2:5], "pibt", "mappo", seed=0)
    both = combined([demos.save(tmp_path / "a.npz"), other.save(tmp_path / "b.npz")])
    assert np.array_equal(both.episodes, np.concatenate([demos.episodes, other.episodes + len(cases)]))
    for name in ("observations", "masks", "actions", "agents", "ticks"):
        assert np.array_equal(getattr(both, name), np.concatenate([getattr(demos, name), getattr(other, name)]))
    assert both.meta["cases"] == demos.meta["cases"] + other.meta["cases"]
    assert [part["expert"] for part in both.meta["parts"]] == ["pibt-pp", "pibt"]
    another = record_demonstrations(load_cases("airport-4")[:1], "pibt-pp", "mappo-n").save(tmp_path / "n.npz")
    with pytest.raises(InputError, match="n.npz: learner: mappo-n is not .*a.npz's mappo"):
        combined([tmp_path / "a.npz", another])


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
    more = tmp_path / "more.npz"
    assert main(["demonstrations", "--cases", "airport-examples", "--from", "pibt", "--every", "20", "--out",
                 str(more)]) == 0
    assert "of them states pibt reached" in capsys.readouterr().out
    reached = Demonstrations.load(more)
    assert reached.meta["reached_by"] == {"controller": "pibt", "checkpoint": None, "every": 20}
    assert len(reached.meta["cases"]) > reached.meta["given_cases"] == len(demos.meta["cases"])
    assert main(["clone", "--demonstrations", str(out), str(more), "--epochs", "1", "--hidden", "8", "--out",
                 str(tmp_path / "both")]) == 0  # the two files as one, DAgger's aggregate
    assert "epoch 1: loss" in capsys.readouterr().out
    for argv, expected in ((["--every", "0", "--from", "pibt"], "--every: expected a whole number from 1"),
                           (["--checkpoint", "x.pt"], "--checkpoint: x.pt: is the policy of --from"),
                           (["--from", "nobody"], "--from: nobody:")):
        assert main(["demonstrations", "--cases", "airport-examples", *argv, "--out", str(tmp_path / "no.npz")]) == 2
        err = capsys.readouterr().err
        assert err.count("\n") == 1 and expected in err, err


def test_cases_whose_observations_differ_are_refused():
    from dataclasses import replace

    case = load_cases("airport-4")[0]
    with pytest.raises(ValueError, match="not the first case's"):
        record_demonstrations([case, replace(case, name="four-way", connectivity=4)], "pibt-pp", "mappo")
