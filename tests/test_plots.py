"""Pictures: each command writes a valid image of the expected size and frame count."""

import csv

import numpy as np
import pytest
from PIL import Image

from mappohr import Footprint, GridMap, save_map
from mappohr.cli import main
from mappohr.evaluate import evaluate
from mappohr.scenario import AgentSpec, Scenario


@pytest.fixture(scope="module")
def small_run(tmp_path_factory):
    folder = tmp_path_factory.mktemp("small")
    blocked = np.zeros((9, 20), bool)
    blocked[4, 3:17] = True
    grid = GridMap(blocked, name="small", path=None)
    path = save_map(grid, folder / "small.map")
    from mappohr import load_map
    grid = load_map(path)
    case = Scenario("pass", grid, (AgentSpec((1, 1), (18, 7)), AgentSpec((18, 1), (1, 7))), Footprint.preset("square-3"), 0.0, 8)
    result = evaluate("dstar", [case])
    result.write(folder)
    return folder, result


def test_plot_writes_a_png_per_case(small_run, tmp_path):
    folder, result = small_run
    assert main(["plot", str(folder / "trajectories.json"), "--out", str(tmp_path)]) == 0
    image = Image.open(tmp_path / "pass.png")
    assert image.format == "PNG" and image.size == (600, 400), "6 x 4 inches at 100 dpi for a small map"
    pixels = np.asarray(image.convert("RGB"))
    assert len(np.unique(pixels.reshape(-1, 3), axis=0)) > 20, "more than a blank canvas"
    assert main(["plot", str(folder / "trajectories.json"), "--out", str(tmp_path / "one"), "--case", "pass"]) == 0
    assert (tmp_path / "one" / "pass.png").exists()
    assert main(["plot", str(folder / "trajectories.json"), "--out", str(tmp_path), "--case", "7"]) == 2


def test_animate_writes_one_frame_per_tick(small_run, tmp_path):
    folder, result = small_run
    out = tmp_path / "pass.gif"
    assert main(["animate", str(folder / "trajectories.json"), "--case", "0", "--out", str(out)]) == 0
    gif = Image.open(out)
    assert gif.format == "GIF" and gif.n_frames == result.rows[0].ticks + 1
    assert gif.size == (400, 280), "5 x 3.5 inches at 80 dpi"
    assert main(["animate", str(folder / "trajectories.json"), "--case", "0", "--out", str(tmp_path / "x.avi")]) == 2


def test_plot_map_draws_eight_headings(tmp_path):
    out = tmp_path / "map.png"
    assert main(["plot-map", "airport", "--footprint", "aircraft", "--out", str(out)]) == 0
    image = Image.open(out)
    assert image.format == "PNG" and image.size[0] == 1600


def test_plot_training_reads_logs(tmp_path):
    runs = []
    for k in range(2):
        run = tmp_path / f"run{k}"
        run.mkdir()
        with open(run / "log.csv", "w", newline="") as handle:
            writer = csv.writer(handle)
            writer.writerow(["ticks", "return", "success", "total"])
            for t in range(5):
                writer.writerow([1000 * (t + 1), 10 * t + k, t / 4, 100 - 10 * t])
        runs.append(str(run))
    out = tmp_path / "curves.png"
    assert main(["plot-training", *runs, "--out", str(out)]) == 0
    assert Image.open(out).size == (1500, 400)
    assert main(["plot-training", str(tmp_path / "nothing"), "--out", str(out)]) == 2
