"""The online ``pibt`` controller: collision-free by construction (checked by the exact-geometry
validator on drawn crowds), never a swap, and head-on meetings in a one-lane corridor resolved."""

import numpy as np
import pytest
import shapely
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st

from mappohr import AgentSpec, Footprint, GridMap, Scenario, load_map, save_map
from mappohr.cases import generate_cases, write_cases
from mappohr.control import make_controller
from mappohr.control.pibt import OnlinePibt
from mappohr.env import make_env
from mappohr.errors import InputError
from mappohr.evaluate import evaluate
from mappohr.validate import rotated, validate_file

SHAPES = {"point": (Footprint.preset("point"), 0.0), "square": (Footprint.preset("square-3"), 0.5)}


def play(case: Scenario, seed: int = 0, name: str = "pibt", hold: float = 0.0):
    """One episode of controller ``name``: the finished world, the controller, and each tick's
    cells. ``hold``: each tick, each agent told to move is held where it is (its action made
    Wait) with this probability, seeded: an aircraft that does not move as told."""
    controller = make_controller(name)
    env = make_env([case], **controller.settings)
    observations, infos = env.reset(seed=seed)
    controller.reset(env, seed)
    rng, wait = np.random.default_rng(seed), env.n_actions - 1  # grid mode: Wait is the last action
    cells = [env.world.cells.copy()]
    while env.agents:
        actions = controller.act(env, observations, infos)
        actions = {a: wait if rng.random() < hold else action for a, action in actions.items()}
        observations, _, _, _, infos = env.step(actions)
        cells.append(env.world.cells.copy())
    return env.world, controller, np.stack(cells)


@pytest.mark.slow
@pytest.mark.parametrize("name", ["pibt", "pibt-pp"])
@settings(max_examples=12, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(seed=st.integers(0, 2**16), density=st.sampled_from([0.0, 0.1, 0.2]), agents=st.integers(2, 8),
       shape=st.sampled_from(sorted(SHAPES)))
def test_drawn_crowds_never_collide_and_the_validator_confirms_every_tick(tmp_path_factory, name, seed, density,
                                                                          agents, shape):
    rng = np.random.default_rng(seed)
    footprint, d = SHAPES[shape]
    folder = tmp_path_factory.mktemp("crowd")
    save_map(GridMap(rng.random((16, 20)) < density), folder / "crowd.map")
    grid = load_map(folder / "crowd.map")
    try:
        cases = generate_cases(grid, agents, 2, None, seed=seed, footprint=footprint, safety_distance=d,
                               min_length=4, max_attempts=20)
    except InputError:
        assume(False)  # a map too cut up for so many: nothing to play
    write_cases(cases, folder / "cases")
    result = evaluate(name, str(folder / "cases"), seed=seed)
    assert not any(agent["collided"] for case in result.cases for agent in case["agents"])
    result.write(folder / "out")
    reports = validate_file(folder / "out" / "trajectories.json")
    assert all(not r.problems for r in reports), [r.problems for r in reports]
    assert sum(r.claimed_success for r in reports) == result.successes


def test_no_two_agents_swap_cells_on_a_crowded_ring():
    grid = np.ones((5, 7), dtype=bool)
    grid[1:4, 1:6] = False
    grid[2, 2:5] = True  # a ring of free cells round a block
    ring = [(1, 1), (2, 1), (3, 1), (4, 1), (5, 1), (5, 2), (5, 3), (4, 3), (3, 3), (2, 3), (1, 3), (1, 2)]
    agents = tuple(AgentSpec(ring[k], ring[(k + 6) % 12]) for k in range(0, 12, 2))
    world, _, cells = play(Scenario("ring", GridMap(grid), agents, Footprint.preset("point"), 0.0, 4))
    assert not world.collided.any()
    for before, after in zip(cells[:-1], cells[1:]):
        for i in range(len(agents)):
            for j in range(len(agents)):
                assert i == j or not ((after[i] == before[j]).all() and (after[j] == before[i]).all())


@pytest.mark.parametrize("name", ["pibt", "pibt-pp"])
def test_two_aircraft_head_on_in_a_one_lane_corridor_give_way_in_the_bay(name):
    # Nose to nose, neither could back out (turning round sweeps the body into the other): the
    # controller sees the meeting coming (pibt-pp: plans everybody at once) and plans the two
    # together, one waiting in the bay.
    grid = np.ones((17, 60), dtype=bool)
    grid[8:17, :] = False      # the corridor, one aircraft with its safety distance high
    grid[0:8, 20:42] = False   # the bay above it
    agents = (AgentSpec((4, 12), (55, 12), heading=0), AgentSpec((55, 12), (4, 12), heading=4))
    case = Scenario("corridor", GridMap(grid), agents, Footprint.preset("aircraft"), 1.0, 4)
    world, controller, _ = play(case, name=name)
    assert world.arrived.all() and not world.collided.any()
    assert controller.report["plans"] >= 1 and controller.report["stalls"] == 0  # foreseen, not stalled into


def column_case() -> Scenario:
    """Three aircraft nose to tail down a corridor one aircraft (with its safety distance) high."""
    grid = np.ones((11, 70), dtype=bool)
    grid[1:10, :] = False
    agents = tuple(AgentSpec((4 + 8 * k, 5), (40 + 8 * k, 5), heading=0) for k in range(3))
    return Scenario("column", GridMap(grid), agents, Footprint.preset("aircraft"), 1.0, 4)


@pytest.mark.parametrize("name", ["pibt", "pibt-cautious"])
def test_a_column_held_at_random_runs_into_itself_unless_cautious(name):
    """Three aircraft nose to tail down a corridor, each held where it is on a third of the ticks
    it is told to move: plain PIBT moves the followers into the space the one ahead leaves, so
    a hold makes them collide; the cautious controller never enters occupied space, and ends."""
    case = column_case()
    collided = []
    for seed in range(3):
        world, _, _ = play(case, seed, name, hold=1 / 3)
        collided.append(bool(world.collided.any()))
        if name == "pibt-cautious":
            assert world.arrived.all()
    assert any(collided) == (name == "pibt")


def test_pibt_pp_plays_its_first_plan_to_the_end_and_plans_again_when_one_is_held():
    """Nobody held: one planning, at the first tick, played to every arrival. Aircraft of the
    column held now and then: the world leaves the plan, and everybody still moving is planned
    again from where they are."""
    case = column_case()
    world, controller, _ = play(case, name="pibt-pp")
    assert world.arrived.all() and controller.report == {"stalls": 0, "plannings": 1, "plans": 1, "no_joint_move": 0}
    _, held, _ = play(case, seed=1, name="pibt-pp", hold=0.05)
    assert held.report["plannings"] > 1 and held.report["plans"] > 1


def drawn_case(seed: int, agents: int, shape: str) -> Scenario:
    """One case of ``agents`` of a :data:`SHAPES` footprint on a drawn 16 x 20 map (a tenth of it
    blocked); a map too cut up for so many is no example (hypothesis draws another)."""
    footprint, d = SHAPES[shape]
    grid = GridMap(np.random.default_rng(seed).random((16, 20)) < 0.1)
    try:
        return generate_cases(grid, agents, 1, None, seed=seed, footprint=footprint, safety_distance=d,
                              min_length=4, max_attempts=20)[0]
    except InputError:
        assume(False)


@pytest.mark.slow
@settings(max_examples=10, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(seed=st.integers(0, 2**16), agents=st.integers(2, 8), shape=st.sampled_from(sorted(SHAPES)))
def test_cautious_crowds_never_collide_whoever_is_held(seed, agents, shape):
    world, _, _ = play(drawn_case(seed, agents, shape), seed, "pibt-cautious", hold=0.3)
    assert not world.collided.any()


@settings(max_examples=8, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(seed=st.integers(0, 2**16), agents=st.integers(2, 8), shape=st.sampled_from(sorted(SHAPES)))
def test_cautious_moves_stay_clear_of_every_placement_at_the_start_of_the_tick(seed, agents, shape):
    """By exact geometry (shapely): a cautious agent that moves ends the tick at least the safety
    distance from where every other agent began it."""
    d = SHAPES[shape][1]
    record = evaluate("pibt-cautious", [drawn_case(seed, agents, shape)], seed=seed).cases[0]
    horizon = max(len(a["states"]) for a in record["agents"])

    def shape_at(agent, t):
        _, x, y, h = agent["states"][min(t, len(agent["states"]) - 1)]
        polygon = rotated(np.array(agent["polygon"], float), h, agent["turns"]) + (x + 0.5, y + 0.5)
        return (x, y, h), shapely.Polygon(polygon)

    for t in range(horizon - 1):
        for i, mover in enumerate(record["agents"]):
            (before, _), (after, body) = shape_at(mover, t), shape_at(mover, t + 1)
            if after == before:
                continue
            for j, other in enumerate(record["agents"]):
                if j != i:
                    gap = shapely.distance(body, shape_at(other, t)[1])
                    assert gap >= d - 1e-9 and (d > 0 or shapely.intersection(body, shape_at(other, t)[1]).area < 1e-9), \
                        (t, i, j, gap)


def test_a_joint_plan_that_parks_an_aircraft_early_is_refused():
    """The world parks an aircraft for good the first time it reaches its goal: a plan that
    passes through the goal before its final arrival could not be played to its end."""
    from mappohr.control.pibt import PibtController
    from mappohr.planning.problem import TimedPath

    controller = PibtController()
    controller.goals = ((2, 0), (5, 5))
    through = TimedPath(np.array([(0, 0), (1, 0), (2, 0), (3, 0), (2, 0)]), np.zeros(5, np.int64), 4.0)
    ending = TimedPath(np.array([(0, 0), (1, 0), (1, 0), (2, 0)]), np.zeros(4, np.int64), 3.0)
    elsewhere = TimedPath(np.array([(5, 5), (5, 6), (5, 5)]), np.zeros(3, np.int64), 2.0)
    assert controller._parks_early([through, elsewhere], np.array([True, False]))
    assert not controller._parks_early([ending, elsewhere], np.array([True, False]))
    assert controller._parks_early([ending, elsewhere], np.array([True, True]))  # (5, 5) at tick 0


def test_settings_out_of_range_are_refused():
    for bad in ({"stall_ticks": 0}, {"foresight": 0}, {"plan_time_limit": 0.0}):
        with pytest.raises(ValueError, match="pibt needs"):
            OnlinePibt(**bad)
    for bad in ({"planner": "cbs"}, {"planner": "pp", "cautious": True}):
        with pytest.raises(ValueError, match="pibt plans with"):
            OnlinePibt(**bad)
