"""``env.render()`` the PettingZoo way, and the frames the animations share with it: each agent
drawn where the world (or the trajectory) has it, its current guide path after a Replan, its
status once it stopped, the caption and legend outside the map, and any number of agents."""

import os
import shutil
import subprocess
import sys
import time

import numpy as np
import pytest
from matplotlib.colors import to_rgb

from mappohr import Footprint, GridMap, load_map, make_env, save_map
from mappohr import plots
from mappohr.evaluate import evaluate
from mappohr.scenario import AgentSpec, Scenario


@pytest.fixture(scope="module")
def passing(tmp_path_factory):
    """Two 3 x 3 squares passing each other on a 24 x 12 map with a wall in row 6."""
    blocked = np.zeros((12, 24), bool)
    blocked[6, 7:17] = True
    grid = load_map(save_map(GridMap(blocked, name="small"), tmp_path_factory.mktemp("map") / "small.map"))
    return Scenario("pass", grid, (AgentSpec((2, 2), (21, 9)), AgentSpec((21, 2), (2, 9))),
                    Footprint.preset("square-3"), 0.5, 8)


def _colour_at(frame: np.ndarray, ax, x: float, y: float) -> np.ndarray:
    """The RGB (0..1) of the frame at data point (x, y) of the map axes."""
    px, py = ax.transData.transform((x, y))
    return frame[int(frame.shape[0] - py), int(px)] / 255.0


def _body(colour: str) -> np.ndarray:
    return 0.8 * np.array(to_rgb(colour)) + 0.2  # the footprint at alpha 0.8 over white


def test_rgb_array_frames_show_every_agent_where_the_world_has_it(passing):
    env = make_env(passing, render_mode="rgb_array")
    env.reset(seed=0)
    env.render()
    stage = env._stage[1]
    for line in stage.guides + stage.trails:  # lines of the agent's colour would blur the test
        line.set_visible(False)
    for _ in range(6):
        frame = env.render()
        ax = stage.axes
        assert frame.dtype == np.uint8 and frame.ndim == 3 and frame.shape[2] == 3
        for i, colour in enumerate(plots.agent_colours(2)):
            x, y = env.world.agents[i].cell
            # The 3 x 3 square spans x - 1 .. x + 2: drawn just inside its corners, not just outside its edges.
            for c in [(x + dx, y + dy) for dx in (-0.7, 1.7) for dy in (-0.7, 1.7)]:
                assert np.abs(_colour_at(frame, ax, *c) - _body(colour)).max() < 0.08
            for c in ((x - 1.2, y + 0.5), (x + 2.2, y + 0.5), (x + 0.5, y - 1.2), (x + 0.5, y + 2.2)):
                assert np.abs(_colour_at(frame, ax, *c) - _body(colour)).max() > 0.2
        env.step({a: 0 for a in env.agents})  # Move
    moved = env.render()
    assert env.world.agents[0].cell[0] >= 7
    assert np.abs(_colour_at(moved, stage.axes, 1.3, 3.5) - _body(plots.agent_colours(2)[0])).max() > 0.2, \
        "agent 0 has left its start: nothing of it is drawn there any more"
    env.close()
    assert env._stage is None


def test_render_draws_the_current_guide_ahead_and_the_trail_behind(passing):
    env = make_env(passing, render_mode="rgb_array")
    env.reset(seed=0)
    for _ in range(4):
        env.step({a: 0 for a in env.agents})
    env.render()
    stage, world = env._stage[1], env.world
    for i in range(2):
        ahead = world.path_cells[i, world.k[i]:world.path_len[i]] + 0.5
        np.testing.assert_array_equal(np.column_stack(stage.guides[i].get_data()), ahead)
        flown = world.trail.cells[:world.tick + 1, i] + 0.5
        np.testing.assert_array_equal(np.column_stack(stage.trails[i].get_data()), flown)
    assert [t.get_text().split()[1] for t in stage.legend] == ["Move", "Move"]
    env.close()


def test_render_without_a_mode_warns_and_a_wrong_mode_is_refused(passing):
    env = make_env(passing)
    env.reset(seed=0)
    with pytest.warns(UserWarning, match="render mode"):
        assert env.render() is None
    with pytest.raises(ValueError, match="render_mode must be one of"):
        make_env(passing, render_mode="ascii")
    assert make_env(passing).metadata["render_modes"] == ["human", "rgb_array"]


def test_human_mode_without_a_display_says_so(passing, monkeypatch):
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    monkeypatch.setattr(sys, "platform", "linux")
    with pytest.raises(ValueError, match="needs a display"):
        make_env(passing, render_mode="human")


HUMAN = """
import matplotlib.pyplot as plt
from mappohr import make_env
env = make_env("airport-examples", render_mode="human")
env.reset(seed=0)
for _ in range(3):
    assert env.render() is None
    env.step({a: 0 for a in env.agents})
assert plt.get_backend().lower() in ("qtagg", "tkagg"), plt.get_backend()
assert env._stage[1].figure.canvas.manager is not None, "a window was made"
env.close()
# PettingZoo's own render test, over every declared mode (through its AEC wrapper).
from pettingzoo.test import render_test
from pettingzoo.utils.conversions import parallel_to_aec
render_test(lambda render_mode: parallel_to_aec(make_env("airport-examples", render_mode=render_mode)))
print("shown")
"""


@pytest.mark.slow
@pytest.mark.skipif(shutil.which("Xvfb") is None, reason="no Xvfb for a virtual display: apt-get install xvfb")
def test_human_mode_opens_a_window_on_a_display(tmp_path):
    pytest.importorskip("tkinter", reason="no Tk for matplotlib's window")
    display = ":97"
    server = subprocess.Popen(["Xvfb", display, "-screen", "0", "1280x1024x24"], stderr=subprocess.DEVNULL)
    try:
        time.sleep(1.0)
        env = {**{k: v for k, v in os.environ.items() if k != "MPLBACKEND"}, "DISPLAY": display}
        done = subprocess.run([sys.executable, "-c", HUMAN], env=env, capture_output=True, text=True, timeout=120)
        assert done.returncode == 0 and "shown" in done.stdout, done.stderr
    finally:
        server.kill()


# --- the frames of animations ---------------------------------------------------------------

def _evaluated(passing, controller, tmp_path):
    evaluate(controller, [passing]).write(tmp_path)
    cases, base = plots.load_trajectories(tmp_path / "trajectories.json")
    return cases[0], base


def test_a_replanned_guide_is_drawn_from_the_tick_it_took_effect(passing, tmp_path):
    case, base = _evaluated(passing, "dstar", tmp_path)
    agent = case["agents"][0]
    states = agent["states"]
    # Hand-made guide log: a new guide from agent 0's cell at tick 3 on.
    _, x3, y3, _ = states[3]
    detour = [[x3, y3], [x3, y3 + 1], agent["goal"]]
    agent["guides"] = [{"tick": 0, "path": agent["guide_path"]}, {"tick": 3, "path": detour}]
    frames, snapshot = plots.case_snapshots(case)
    before, after = snapshot(2), snapshot(3)
    first = np.array(agent["guide_path"])
    _, x2, y2, _ = states[2]
    start = int(np.flatnonzero((first == (x2, y2)).all(axis=1))[-1])
    np.testing.assert_array_equal(before.guides[0], first[start:]), "the guide ahead of the agent"
    np.testing.assert_array_equal(after.guides[0], np.array(detour))
    stage = plots.case_stage(case, base)
    stage.draw(after)
    np.testing.assert_array_equal(np.column_stack(stage.guides[0].get_data()), np.array(detour) + 0.5)
    stage.close()


def test_labels_say_the_last_action_then_the_status(passing, tmp_path):
    case, _ = _evaluated(passing, "dstar", tmp_path)
    frames, snapshot = plots.case_snapshots(case)
    for i, agent in enumerate(case["agents"]):
        arrival = agent["arrival_tick"]
        assert snapshot(0).labels[i] == "start"
        for t in range(1, frames):
            expected = "arrived" if t >= arrival else agent["actions"][t - 1]
            assert snapshot(t).labels[i] == expected
    # A collided agent is shown as collided from the tick it collided on, not before.
    agent = case["agents"][1]
    agent.update(arrival_tick=None, stopped="collided", stopped_tick=4)
    assert [snapshot(t).labels[1] for t in (3, 4, frames - 1)] == [agent["actions"][2], "collided", "collided"]


def test_caption_and_legend_lie_outside_the_map(passing, tmp_path):
    case, base = _evaluated(passing, "dstar", tmp_path)
    stage = plots.case_stage(case, base)
    frames, snapshot = plots.case_snapshots(case)
    stage.draw(snapshot(frames - 1))
    stage.rgb()
    renderer = stage.figure.canvas.get_renderer()
    box = stage.axes.get_window_extent(renderer)
    for text in [stage.caption, *stage.legend]:
        assert not text.get_window_extent(renderer).overlaps(box), f"{text.get_text()!r} lies on the map"
    assert stage.caption.get_text().startswith(f"tick {frames - 1}: 0 on the way, 2 arrived")
    assert "dstar on pass" in stage.axes.get_title(loc="left")
    stage.close()


def test_every_agent_gets_its_own_colour_and_a_legend_row_or_a_count(tmp_path):
    blocked = np.zeros((40, 60), bool)
    grid = GridMap(blocked, name="open")
    for count, listed in ((40, True), (120, False)):
        shapes = plots.footprint_shapes([[-0.5, -0.5], [0.5, -0.5], [0.5, 0.5], [-0.5, 0.5]], False, 0.0)
        goals = np.array([[k % 60, k // 60] for k in range(count)])
        stage = plots.Stage(plots.terrain(grid), [shapes] * count, goals, "many")
        assert len({p.get_facecolor() for p in stage.bodies}) == count
        snapshot = plots.Snapshot(1, np.column_stack([goals, np.zeros(count, int)]), [g[None] for g in goals],
                                  [np.repeat(g[None], 2, axis=0) for g in goals], ["arrived"] * count)
        stage.draw(snapshot)
        assert stage.listed is listed
        if listed:
            assert [t.get_text() for t in stage.legend] == [f"{i:>3} arrived" for i in range(count)]
        else:
            assert f"{count} arrived" in stage.summary.get_text()
        stage.close()
