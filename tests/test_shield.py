"""The shields: with no weight on the policy ``mappo-shield`` is ``pibt`` move for move; with a
policy that wants to wait, nobody moves at the first tick but whom pibt plans, whether the
policy ranks or gives its first choice; whatever an (untrained) policy prefers, every episode
is collision-free by the exact-geometry validator; an exported policy plays as its checkpoint,
without torch; the shipped mappo-n plays under both shields; in training, the shield plays the
joint move and the samples keep the policy's draws."""

import subprocess
import sys

import numpy as np
import pytest
import torch

from mappohr import load_cases, make_env
from mappohr.control.pibt import PibtController
from mappohr.control.registry import GRID, make_controller
from mappohr.control.shield import PibtShield, ShieldedController
from mappohr.learn.config import SettingError, TrainSettings
from mappohr.learn.mappo import EnvSlot, Learner, Progress, collect, train
from mappohr.errors import InputError
from mappohr.evaluate import run_case
from mappohr.learn.registry import train_algo
from mappohr.validate import validate_file


@pytest.fixture(scope="module")
def untrained(tmp_path_factory):
    """An untrained mappo (grid-mode) checkpoint, written by its own training of 0 ticks."""
    out = tmp_path_factory.mktemp("shield")
    return str(train_algo("mappo", load_cases("airport-examples"), out / "mappo", steps=0, num_envs=1,
                          progress_bar=False))


def states(episode) -> list:
    return [agent["states"] for agent in episode.record["agents"]]


@pytest.mark.slow
def test_with_no_weight_on_the_policy_the_shield_is_pibt(untrained):
    pibt = PibtController()
    pibt.settings = dict(GRID)
    for case in load_cases("airport-4")[:2]:
        shielded = run_case(ShieldedController(untrained, weight=0.0), case, 7)
        assert states(shielded) == states(run_case(pibt, case, 7)), case.name


@pytest.mark.parametrize("choice", ["rank", "first"])
def test_a_policy_that_wants_to_wait_keeps_everybody_still_but_pibt_s_plannings(untrained, choice):
    """Every agent waits at the first tick but those in pibt's joint plan of a head-on meeting,
    which the shield keeps (the policy orders PIBT's candidates, not the plan's placements)."""
    shield = ShieldedController(untrained, choice)
    with torch.no_grad():
        head = shield.policy.actor.head
        head.weight.zero_()
        head.bias.fill_(-10.0)
        head.bias[-1] = 10.0  # Wait, the last grid action
    for case in load_cases("airport-8")[:3]:
        env = make_env([case], **shield.settings)
        observations, infos = env.reset(seed=0)
        shield.reset(env, 0)
        actions = shield.act(env, observations, infos)
        waiting = [actions[a] == shield.wait for a in env.possible_agents]
        assert waiting == [not planned for planned in shield.group], case.name


@pytest.mark.slow
def test_whatever_the_policy_prefers_the_shield_never_collides(untrained, tmp_path):
    from mappohr.evaluate import evaluate

    result = evaluate(ShieldedController(untrained), load_cases("airport-8")[:2])
    result.write(tmp_path)
    reports = validate_file(tmp_path / "trajectories.json")
    assert len(reports) == 2 and not any(r.problems for r in reports)


@pytest.fixture(scope="module")
def exported(untrained, tmp_path_factory):
    """The untrained mappo policy exported as ONNX."""
    from mappohr.control.export import export_onnx
    return str(export_onnx(tmp_path_factory.mktemp("onnx") / "mappo.onnx", untrained))


@pytest.mark.parametrize("choice", ["rank", "first"])
def test_the_shield_plays_an_exported_policy_as_it_plays_its_checkpoint(untrained, exported, choice):
    case = load_cases("airport-4")[0]
    shielded = [ShieldedController(path, choice) for path in (untrained, exported)]
    assert [type(s.policy).__name__ for s in shielded] == ["TorchPolicy", "OnnxPolicy"]
    assert shielded[1].name == f"mappo{'-first' if choice == 'first' else '-shield'}"
    want, got = (run_case(s, case, 3) for s in shielded)
    assert states(got) == states(want) and got.metrics.row()["success"]


SNIPPET = """
import sys
sys.modules["torch"] = None  # unimportable: the shield must run on onnxruntime alone
from mappohr import load_cases
from mappohr.evaluate import evaluate
result = evaluate("mappo-first", load_cases("airport-4")[:1], checkpoint=sys.argv[1])
print(result.rows[0].success, sys.modules["torch"])
"""


@pytest.mark.slow
def test_the_shield_of_an_exported_policy_runs_without_torch(exported):
    done = subprocess.run([sys.executable, "-c", SNIPPET, exported], capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr
    assert done.stdout.split() == ["1", "None"]


@pytest.mark.slow
def test_the_shipped_mappo_n_plays_under_both_shields_without_a_checkpoint(tmp_path):
    """The package ships mappo-n's policy (the clone of pibt-pp): its file holds only what plays
    it, and under either shield it solves cases of 2 and 8 aircraft that the exact-geometry
    validator accepts."""
    from mappohr.evaluate import evaluate
    from mappohr.learn.checkpoint import read
    from mappohr.learn.registry import shipped_policy

    data = read(shipped_policy("mappo-n"))
    assert data["layout"]["agents"] == "any" and data["layout"]["mode"] == "grid" and "critic" not in data
    for name in ("mappo-n-first", "mappo-n-shield"):
        result = evaluate(name, load_cases("airport-test")[:2] + load_cases("lax-8")[:1])
        assert [row.success for row in result.rows] == [1, 1, 1], name
        result.write(tmp_path / name)
        assert not any(r.problems for r in validate_file(tmp_path / name / "trajectories.json")), name


def test_a_checkpoint_of_another_action_space_or_learner_is_refused(tmp_path, untrained):
    with pytest.raises(InputError, match="a mappo checkpoint, not mappo-n: use --controller mappo-first"):
        make_controller("mappo-n-first", untrained)
    guided = str(train_algo("mappohr", load_cases("airport-examples"), tmp_path / "mappohr", steps=0, num_envs=1,
                            progress_bar=False))
    with pytest.raises(InputError, match="whose actions are not grid moves"):
        ShieldedController(guided)
    with pytest.raises(ValueError, match="needs --checkpoint"):
        ShieldedController(None)


class Watched(PibtShield):
    """The training's shield, keeping what it was asked and what it answered."""

    def __init__(self):
        super().__init__()
        self.asked, self.answered = [], []

    def act_on(self, env, observations, infos, first):
        actions = super().act_on(env, observations, infos, first)
        self.asked.append(dict(first))
        self.answered.append({i: actions[a] for i, a in enumerate(env.possible_agents) if a in actions})
        return actions


def _untrained_rollout(shield):
    settings = TrainSettings(algo="mappo-n", shield=shield is not None, num_envs=1, ticks_per_update=300, seed=0)
    slot = EnvSlot(make_env(load_cases("airport-8-train")[:3], **settings.env_settings()), shield=shield)
    size = slot.env.layout.size
    torch.manual_seed(0)
    learner = Learner.build(settings, size, 3 * size, slot.env.n_actions)
    sequences, episodes = collect([slot], learner, settings, np.random.default_rng(0), Progress(),
                                  torch.Generator().manual_seed(0))
    collisions = -sum(e["components"]["collision"] for e in episodes) / 100 + int(slot.env.world.collided.sum())
    return sequences, episodes, collisions, int(slot.env.world.arrived.sum())


@pytest.mark.slow
def test_in_training_the_shield_plays_the_joint_move_and_the_samples_keep_the_policy_s_choices():
    """An untrained mappo-n brings nobody to the goal on its own; with the shield in the loop
    every episode is solved without a collision, each sample holds the action the policy drew
    (the shield's first choice), and the world plays the shield's answer, which overrules some."""
    _, episodes, _, arrived = _untrained_rollout(None)
    assert arrived == 0 and not any(e["success"] for e in episodes)
    shield = Watched()
    sequences, episodes, collisions, _ = _untrained_rollout(shield)
    assert collisions == 0 and episodes and all(e["success"] for e in episodes)
    drawn = [s.action for seq in sequences for s in seq]
    asked = [a for first in shield.asked for a in first.values()]
    assert sorted(drawn) == sorted(asked) and len(drawn) > 500
    overruled = sum(first[i] != answer[i] for first, answer in zip(shield.asked, shield.answered) for i in first)
    assert 0 < overruled < len(asked)


def test_the_shield_in_training_takes_grid_learners_only():
    with pytest.raises(SettingError, match="shield"):
        TrainSettings(algo="mappohr-n", shield=True)
    with pytest.raises(SettingError, match="make_shield"):
        train(TrainSettings(algo="mappo-n", shield=True, steps=0), load_cases("airport-examples"), "unused")
