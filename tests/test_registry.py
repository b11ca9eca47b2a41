"""The registries of controllers and learners: every name builds and runs, --help lists them
all from the registry, unknown names are answered with the valid ones, and a controller
registered here, in the test, runs through evaluate with nothing else to change."""

import csv
import json

import pytest

from mappohr import load_cases
from mappohr.cli import main
from mappohr.control import Controller, registry
from mappohr.control.registry import CONTROLLERS, VALIDITY, ControllerSpec, Options, make_controller, register
from mappohr.env.settings import DECISION_CAP
from mappohr.env.world import MOVE, WAIT
from mappohr.evaluate import evaluate, run_case
from mappohr.learn.registry import LEARNERS, learner, train_algo


@pytest.fixture
def scratch_registry():
    """Registrations made in a test end with it."""
    before = dict(CONTROLLERS)
    yield
    CONTROLLERS.clear()
    CONTROLLERS.update(before)


@pytest.fixture(scope="module")
def untrained(tmp_path_factory):
    """An untrained checkpoint of every learner, written by its own training (0 ticks), and
    MAPPOHR's exported for the onnx controller."""
    from mappohr.control.export import export_onnx

    out = tmp_path_factory.mktemp("untrained")
    cases = load_cases("airport-examples")
    files = {name: str(train_algo(name, cases, out / name, steps=0, num_envs=1, progress_bar=False))
             for name in LEARNERS}
    return {**files, "onnx": str(export_onnx(out / "mappohr.onnx", files["mappohr"]))}


@pytest.mark.slow
def test_every_registered_controller_builds_and_runs_a_case(untrained):
    case = load_cases("airport-examples")[:1]
    assert set(untrained) <= set(CONTROLLERS), "every learner is a controller of the same name"
    for name, spec in CONTROLLERS.items():
        options = Options(checkpoint=untrained[spec.learner or name] if spec.takes_checkpoint else None)
        controller = spec.build(options)
        assert controller.settings == dict(spec.settings), name
        result = evaluate(controller, case)
        assert result.controller == name and len(result.rows) == 1
        assert result.cases[0]["mode"] == spec.settings["mode"], name
        # Rules and the cap are what the registration says: a guided run under the rule mask
        # never decides more often than the cap allows each agent.
        if spec.settings["rule_mask"]:
            assert result.rows[0].decisions <= 2 * spec.settings["decision_cap"]


def test_evaluate_help_lists_every_controller_with_its_help_line(capsys):
    assert main(["evaluate", "--help"]) == 0
    text = capsys.readouterr().out
    lines = text.splitlines()
    for name, spec in CONTROLLERS.items():
        line = next((line for line in lines if line.split()[:1] == [name] and spec.help in line), None)
        assert line is not None, f"{name}: no line with its help in evaluate --help"
        assert spec.environment() in line
    assert "per case, for cbs, pp, lacam, pibt-pp (defaults: cbs 60 s, pp 60 s, lacam 10 s, pibt-pp 30 s)" in " ".join(text.split())


def test_train_help_lists_every_learner(capsys):
    assert main(["train", "--help"]) == 0
    text = capsys.readouterr().out
    for name, spec in LEARNERS.items():
        assert f"  {name}" in text and spec.help in text


def test_unknown_names_and_options_are_answered_with_the_valid_ones(capsys):
    with pytest.raises(ValueError, match="unknown controller 'nope': expected one of " + ", ".join(CONTROLLERS)):
        make_controller("nope")
    with pytest.raises(ValueError, match="unknown algorithm 'nope': expected one of " + ", ".join(LEARNERS)):
        learner("nope")
    assert main(["evaluate", "--controller", "nope", "--cases", "airport-examples"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and all(name in err for name in CONTROLLERS)
    for argv, expected in (
            (["--controller", "dstar", "--sample"],
             "takes no --sample (only mappohr, mappoh, mappo, ppohr, mappohr-n, mappo-n, mappo-first, mappo-n-first do)"),
            (["--controller", "rules", "--time-limit", "5"], "takes no --time-limit (only cbs, pp, lacam, pibt-pp do)"),
            (["--controller", "random", "--checkpoint", "x.pt"],
             "takes no --checkpoint (only mappohr, mappoh, mappo, ppohr, mappohr-n, mappo-n, maddpg, mappo-shield, "
             "mappo-first, mappo-n-shield, mappo-n-first, onnx do)"),
            (["--controller", "cbs", "--time-limit", "0"], "--time-limit: expected a number greater than 0")):
        assert main(["evaluate", "--cases", "airport-examples", *argv]) == 2
        assert expected in capsys.readouterr().err
    assert main(["compare", "--algos", "mappohr,nope", "--steps", "10", "--out", "unused"]) == 2
    assert "unknown algorithms ['nope']: expected some of " + ", ".join(LEARNERS) in capsys.readouterr().err
    assert main(["train", "--algo", "nope", "--out", "unused"]) == 2
    assert "invalid choice: 'nope'" in capsys.readouterr().err
    assert main(["train", "--algo", "maddpg", "--preset", "paper", "--steps", "1", "--cases", "airport-examples",
                 "--out", "unused"]) == 2
    assert "maddpg has the presets fast, not 'paper'" in capsys.readouterr().err


class WaitThenMove(Controller):
    """A toy controller: every agent Waits for its first ``ticks`` ticks, then Moves."""

    name = "toy"

    def __init__(self, ticks: int):
        self.ticks = ticks

    def reset(self, env, seed):
        """Nothing to reset."""

    def act(self, env, observations, infos):
        """Wait, then Move."""
        return {a: WAIT if env.world.tick < self.ticks else MOVE for a in env.agents}


def test_a_controller_registered_in_a_test_runs_through_evaluate(scratch_registry, tmp_path, capsys):
    register(ControllerSpec("toy", "waits a while, then follows its guide path", VALIDITY,
                            lambda options: WaitThenMove(5)))
    with pytest.raises(ValueError, match="registered already"):
        register(ControllerSpec("toy", "again", VALIDITY, lambda options: WaitThenMove(5)))
    assert main(["evaluate", "--help"]) == 0
    assert "waits a while, then follows its guide path" in capsys.readouterr().out
    assert main(["evaluate", "--controller", "toy", "--cases", "airport-examples", "--out", str(tmp_path)]) == 0
    assert "cases solved" in capsys.readouterr().out
    rows = list(csv.DictReader(open(tmp_path / "results.csv")))
    trajectories = json.loads((tmp_path / "trajectories.json").read_text())
    follow = evaluate("follow", "airport-examples")
    # Always-Move, five ticks late: the same meetings (both cases collide), each five ticks later.
    assert [r["controller"] for r in rows] == ["toy", "toy"] and trajectories["controller"] == "toy"
    assert [int(r["ticks"]) for r in rows] == [f.ticks + 5 for f in follow.rows]
    assert [int(r["success"]) for r in rows] == [f.success for f in follow.rows]
    for case in trajectories["cases"]:
        assert all(agent["actions"][:6] == ["Wait"] * 5 + ["Move"] for agent in case["agents"])
    assert main(["evaluate", "--controller", "toy", "--cases", "airport-examples", "--checkpoint", "x.pt"]) == 2
    assert "takes no --checkpoint" in capsys.readouterr().err


def test_a_controller_runs_under_its_registration_s_settings(scratch_registry):
    spec = register(ControllerSpec("ruled", "runs under the rules", registry.RULES, lambda options: WaitThenMove(0)))
    controller = spec.build()
    assert controller.settings == registry.RULES and controller.settings["decision_cap"] == DECISION_CAP
    assert run_case(controller, load_cases("airport-examples")[0], 0).world.settings.rule_mask
    with pytest.raises(ValueError, match="has no settings: build it with make_controller"):
        run_case(WaitThenMove(0), load_cases("airport-examples")[0], 0)
