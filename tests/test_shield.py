"""The shield (``mappo-shield``): with no weight on the policy it is ``pibt`` move for move; with
a policy that wants to wait, nobody moves but whom pibt plans; whatever an (untrained) policy prefers, every
episode is collision-free by the exact-geometry validator."""

import pytest
import torch

from mappohr import load_cases, make_env
from mappohr.control.pibt import PibtController
from mappohr.control.registry import GRID
from mappohr.control.shield import ShieldedController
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


def test_a_policy_that_wants_to_wait_keeps_everybody_still_but_pibt_s_plannings(untrained):
    """Every agent waits at the first tick but those in pibt's joint plan of a head-on meeting,
    which the shield keeps (the policy ranks PIBT's candidates, not the plan's placements)."""
    shield = ShieldedController(untrained)
    with torch.no_grad():
        shield.actor.head.weight.zero_()
        shield.actor.head.bias.fill_(-10.0)
        shield.actor.head.bias[-1] = 10.0  # Wait, the last grid action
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


def test_a_checkpoint_of_another_action_space_is_refused(tmp_path):
    guided = str(train_algo("mappohr", load_cases("airport-examples"), tmp_path / "mappohr", steps=0, num_envs=1,
                            progress_bar=False))
    with pytest.raises(InputError, match="whose actions are not grid moves"):
        ShieldedController(guided)
    with pytest.raises(ValueError, match="needs --checkpoint"):
        ShieldedController(None)
