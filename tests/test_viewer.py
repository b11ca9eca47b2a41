"""mappohr view: the page is self-contained, embeds exactly what the trajectories file says
(states, placed polygons, safety zones, guides, the metrics so far against the evaluation's own
per-agent figures), and a real headless browser draws each agent where the file puts it."""

import csv
import fcntl
import json
import os
import re
import shutil
import signal
import subprocess
import tempfile

import numpy as np
import pytest
import shapely
from matplotlib.colors import to_rgb
from PIL import Image

from mappohr import load_map, plots, viewer
from mappohr.cli import main
from mappohr.evaluate import evaluate


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    """dstar on the two airport examples: aircraft that turn, safety distance 1, one that waits
    and one that detours (Added > 0)."""
    folder = tmp_path_factory.mktemp("run")
    evaluate("dstar", "airport-examples").write(folder)
    return folder


@pytest.fixture(scope="module")
def page(run):
    """The page of every case, its text and its embedded data."""
    assert main(["view", str(run / "trajectories.json")]) == 0
    html = (run / "view.html").read_text(encoding="utf-8")
    return html, viewer.embedded_data(html)


def cases_of(run):
    return json.loads((run / "trajectories.json").read_text())["cases"]


# --- The file --------------------------------------------------------------------------------

def test_the_page_needs_no_network(page):
    html, _ = page
    for outside in ("http://", "https://", "ftp://", "<link", "@import", "url(", "src=", "href=", "<iframe", "<img"):
        assert outside not in html.lower(), outside
    assert re.search(r"<script[^>]*\bsrc", html) is None
    assert html.count("<script") == 2, "the data and the code, both inline"


def test_default_out_is_beside_the_file_and_printed(run, capsys):
    (run / "view.html").unlink(missing_ok=True)
    assert main(["view", str(run / "trajectories.json")]) == 0
    assert capsys.readouterr().out.strip() == str(run / "view.html")
    assert (run / "view.html").is_file()
    assert not list(run.glob(".view.html.*")), "no temporary file left"


def test_a_write_that_fails_midway_leaves_the_old_page(run, tmp_path, monkeypatch):
    old = tmp_path / "view.html"
    old.write_text("the old page")
    monkeypatch.setattr(viewer, "page", lambda data: "<html>" + "x" * 100_000 + "\ud800")  # cannot be UTF-8
    with pytest.raises(UnicodeEncodeError):
        viewer.write_viewer(run / "trajectories.json", old)
    assert old.read_text() == "the old page" and [p.name for p in tmp_path.iterdir()] == ["view.html"]


def test_every_case_by_default_one_with_case(run, page, tmp_path, capsys):
    _, data = page
    assert [c["name"] for c in data["cases"]] == [c["name"] for c in cases_of(run)]
    assert len(data["maps"]) == 1, "cases on the same map share it"
    for which, name in (("1", cases_of(run)[1]["name"]), (cases_of(run)[0]["name"], cases_of(run)[0]["name"])):
        out = tmp_path / f"one-{which}.html"
        assert main(["view", str(run / "trajectories.json"), "--case", which, "--out", str(out)]) == 0
        assert capsys.readouterr().out.strip() == str(out)
        assert [c["name"] for c in viewer.embedded_data(out.read_text())["cases"]] == [name]


@pytest.mark.parametrize("argv, says", [
    (["--case", "7"], "out of range"), (["--case", "nobody"], "no case named"),
    (["--out", "{tmp}/v.png"], "--out"), (["--out", "{tmp}"], "--out")])
def test_bad_arguments_give_one_line_and_exit_2(run, tmp_path, capsys, argv, says):
    argv = [a.replace("{tmp}", str(tmp_path)) for a in argv]
    assert main(["view", str(run / "trajectories.json"), *argv]) == 2
    out, err = capsys.readouterr()
    assert err.count("\n") == 1 and says in err and "Traceback" not in err, err
    assert not list(tmp_path.glob("*.html"))


def test_a_malformed_file_is_named_in_one_line(run, tmp_path, capsys):
    def agent0(key, value):
        return lambda d: d["cases"][0]["agents"][0].__setitem__(key, value)

    changes = {"states off the map": (agent0("states", [[0, 500, 5, 0]]), "states leave the 171 x 111 map"),
               "negative states": (agent0("states", [[0, -1, 5, 0]]), "states leave"),
               "goal off the map": (agent0("goal", [5, 111]), "goal must be [x, y] on the map"),
               "goal junk": (agent0("goal", "home"), "goal must be"),
               "guides junk": (agent0("guides", [{"tick": 0}]), "guides must be"),
               "turns junk": (agent0("turns", "yes"), "turns must be true or false")}
    for name, (change, says) in changes.items():
        data = json.loads((run / "trajectories.json").read_text())
        change(data)
        if "states" in name:
            data["cases"][0]["agents"][0]["actions"] = []
        broken = tmp_path / f"{name.replace(' ', '-')}.json"
        broken.write_text(json.dumps(data))
        assert main(["view", str(broken)]) == 2, name
        err = capsys.readouterr().err
        assert err.count("\n") == 1 and err.startswith(str(broken)) and says in err and "Traceback" not in err, err
        assert not (tmp_path / "view.html").exists()


# --- What the page embeds --------------------------------------------------------------------

def test_states_polygons_and_zones_round_trip(run, page):
    _, data = page
    for case, shown in zip(cases_of(run), data["cases"]):
        d = case["safety_distance"]
        assert shown["ticks"] == max(len(a["states"]) for a in case["agents"])
        colours = plots.agent_colours(len(case["agents"]))
        for agent, a, colour in zip(case["agents"], shown["agents"], colours):
            states = np.array(agent["states"])
            assert a["id"] == agent["id"] and a["colour"] == colour and a["goal"] == agent["goal"]
            n = len(states)
            assert (a["x"][:n], a["y"][:n], a["h"][:n]) == tuple(states[:, k].tolist() for k in (1, 2, 3))
            assert a["actions"][:n - 1] == agent["actions"]
            assert a["guides"] == agent["guides"] and a["guides"][0] == {"tick": 0, "path": agent["guide_path"]}
            if agent["replans"]:
                assert len(a["guides"]) > 1, "every Replan that found a path is in the page's guide history"
            for _, x, y, h in agent["states"][::7]:
                placed = np.array(a["body"][h]) + (x + 0.5, y + 0.5)
                assert np.allclose(placed, plots._placed(agent, x, y, h), atol=1e-3)
                zone = shapely.Polygon(np.array(a["zone"][h]) + (x + 0.5, y + 0.5))
                exact = shapely.Polygon(plots._placed(agent, x, y, h)).buffer(d)
                assert zone.symmetric_difference(exact).area < 0.02 * exact.area
            if agent["turns"]:
                assert a["body"][0] != a["body"][2], "an aircraft turns with its heading"


def test_the_map_round_trips(run, page):
    _, data = page
    grid = data["maps"][data["cases"][0]["map"]]
    cells = np.repeat(grid["kinds"], grid["runs"]).reshape(grid["height"], grid["width"])
    assert (cells == plots._terrain(cases_of(run)[0], run)).all()
    assert set(grid["kinds"]) == {0, 1} and len(data["colours"]) == 3  # pavement and obstacles, no grass


@pytest.fixture(scope="module")
def failed_run(tmp_path_factory):
    """follow on the same examples: every agent collides, Waiting runs to the tick limit."""
    folder = tmp_path_factory.mktemp("failed")
    evaluate("follow", "airport-examples").write(folder)
    return folder


@pytest.mark.parametrize("which", ["run", "failed_run"])
def test_metrics_so_far_end_at_the_evaluations_own_figures(which, request):
    run = request.getfixturevalue(which)
    data = viewer.embedded_data(viewer.write_viewer(run / "trajectories.json").read_text())
    with open(run / "agents.csv", newline="") as handle:
        own = {(r["case"], int(r["agent"])): r for r in csv.DictReader(handle)}
    for case, shown in zip(cases_of(run), data["cases"]):
        for agent, a in zip(case["agents"], shown["agents"]):
            row = own[(case["name"], agent["id"])]
            assert a["final"]["added"] == pytest.approx(float(row["added"]), abs=1e-3)
            assert a["final"]["waiting"] == int(row["waiting"])
            added, waiting = np.array(a["added"]), np.array(a["waiting"])
            assert added[0] == 0 and waiting[0] == 0, "nothing is owed at the start of a shortest way"
            assert (np.diff(added) >= -1e-6).all() and (np.diff(waiting) >= 0).all()
            cells = np.array(agent["states"])[:, 1:3]
            stayed = (np.diff(cells, axis=0) == 0).all(axis=1)
            t = len(cells) // 2  # halfway: the stays so far, none after the arrival
            assert waiting[t] == stayed[:min(t, agent["arrival_tick"] or t)].sum()
        assert sum(a["final"]["added"] for a in shown["agents"]) == pytest.approx(case["metrics"]["added"], abs=1e-2)
        assert sum(a["final"]["waiting"] for a in shown["agents"]) == case["metrics"]["waiting"]
    finals = [a["final"] for c in data["cases"] for a in c["agents"]]
    if which == "run":
        assert any(f["added"] > 1 for f in finals) and any(f["waiting"] > 0 for f in finals), "a detour, a wait"
        assert all(f["limit_ticks"] == 0 for f in finals)
    else:
        assert all(f["limit_ticks"] > 0 for f in finals), "the ticks to the limit join the final Waiting"


def test_a_guide_history_is_shown_tick_by_tick(run, tmp_path):
    data = json.loads((run / "trajectories.json").read_text())
    agent = data["cases"][0]["agents"][0]
    detour = [list(c) for c in agent["guide_path"][10:]]
    agent["guides"] = [{"tick": 0, "path": agent["guide_path"]}, {"tick": 10, "path": detour}]
    data["cases"][0]["agents"][1].pop("guides")  # an older file: the global guide throughout
    (tmp_path / "trajectories.json").write_text(json.dumps(data))
    written = viewer.write_viewer(tmp_path / "trajectories.json", case=0)
    shown = viewer.embedded_data(written.read_text())["cases"][0]["agents"]
    assert shown[0]["guides"] == agent["guides"]
    assert shown[1]["guides"] == [{"tick": 0, "path": data["cases"][0]["agents"][1]["guide_path"]}]
    agent["guides"] = [{"tick": "soon", "path": []}]
    (tmp_path / "trajectories.json").write_text(json.dumps(data))
    with pytest.raises(ValueError, match="guides"):
        viewer.write_viewer(tmp_path / "trajectories.json")


def test_no_browser_is_a_clear_error(monkeypatch, tmp_path):
    monkeypatch.setattr(shutil, "which", lambda name: None)
    with pytest.raises(RuntimeError, match="apt-get install chromium"):
        viewer.screenshot(tmp_path / "view.html", tmp_path / "x.png", tick=0)


# --- In a real browser -----------------------------------------------------------------------

def browser():
    try:
        return viewer.find_chromium()
    except RuntimeError:
        pytest.skip("no chromium: apt-get install chromium (or put chromium, chromium-browser or google-chrome "
                    "on PATH) to run the browser tests")


def transform(dom: str) -> tuple[float, float, float]:
    """(left, top, scale) that the page wrote on its <body>."""
    body = re.search(r"<body([^>]*)>", dom).group(1)
    value = {k: float(v) for k, v in re.findall(r'data-(left|top|scale)="([-0-9.]+)"', body)}
    return value["left"], value["top"], value["scale"]


def colour_at(pixels: np.ndarray, left, top, scale, x: float, y: float) -> np.ndarray:
    """The pixel at map point (x, y), the map's cells being [x, x+1] x [y, y+1]."""
    return pixels[int(top + scale * y), int(left + scale * x)].astype(int)


def rgb(hex_colour: str) -> np.ndarray:
    return np.round(np.array(to_rgb(hex_colour)) * 255).astype(int)


@pytest.mark.slow
@pytest.mark.parametrize("which", [0, 1])
@pytest.mark.parametrize("trails", [0, 1])
def test_the_browser_draws_each_agent_where_the_file_says(run, page, tmp_path, which, trails):
    """At a tick on the way, each agent's polygon covers its cell centre in its colour; the
    places it was at or will be, where nobody is now, show the free map's colour, or, with the
    trails shown, its colour where it has been (away from the others' trails)."""
    browser()
    _, data = page
    case, shown = cases_of(run)[which], data["cases"][which]
    tick = min(len(a["states"]) for a in case["agents"]) // 3  # on the way: nobody at its goal yet
    hide = {"scale": 3, "guides": 0, "trails": trails}  # guide paths would cover the places checked
    html, size = run / "view.html", (1100, 700)
    left, top, scale = transform(viewer.dump_dom(html, tick, which, size, **hide))
    assert scale == 3
    pixels = np.asarray(Image.open(viewer.screenshot(html, tmp_path / "shot.png", tick, which, size, **hide))
                        .convert("RGB"))
    assert pixels.shape[:2] == (size[1], size[0])
    now = [shapely.Polygon(plots._placed(a, *a["states"][tick][1:])).buffer(case["safety_distance"])
           for a in case["agents"]]
    goals = [shapely.Point(np.add(a["goal"], 0.5)) for a in case["agents"]]
    flown = [shapely.LineString(np.array(a["states"])[:tick + 1, 1:3] + 0.5) for a in case["agents"]]
    checked = {"colour": 0, "free": 0}
    for i, (agent, a) in enumerate(zip(case["agents"], shown["agents"])):
        _, x, y, _ = agent["states"][tick]
        assert np.abs(colour_at(pixels, left, top, scale, x + 0.5, y + 0.5) - rgb(a["colour"])).max() <= 2, \
            f"agent {agent['id']} at its tick-{tick} cell"
        others = [line for j, line in enumerate(flown) if j != i]
        for t, px, py, _ in agent["states"][::5]:
            point = shapely.Point(px + 0.5, py + 0.5)
            if min(shape.distance(point) for shape in now + goals) <= 3:
                continue  # someone is (or stops) near: not a place to read
            if trails and min(line.distance(point) for line in others) <= 2:
                continue  # another agent's trail may lie over its own
            on_trail = trails and (t <= tick or flown[i].distance(point) <= 2)
            if trails and t > tick and on_trail:
                continue  # where it will be, but its own trail passes near already
            expected = a["colour"] if on_trail else data["colours"][0]
            assert np.abs(colour_at(pixels, left, top, scale, px + 0.5, py + 0.5) - rgb(expected)).max() <= 2, \
                f"agent {agent['id']}: ({px}, {py}) at tick {tick} is not {expected}"
            checked["colour" if on_trail else "free"] += 1
    assert checked["free"] >= 5 and (checked["colour"] >= 5 or not trails), checked


@pytest.mark.slow
def test_square_robots_without_safety_distance_on_a_map_of_their_own(tmp_path):
    """Footprints that do not turn, no safety zone, a map file named relative to the record,
    with grass in its corner drawn in grass's colour."""
    from mappohr import Footprint, GridMap, save_map
    from mappohr.scenario import AgentSpec, Scenario

    blocked, grass = np.zeros((9, 20), bool), np.zeros((9, 20), bool)
    blocked[4, 3:17] = True
    grass[:3, 8:12] = True  # the wide squares' bodies pass over it, their centres go round
    grid = load_map(save_map(GridMap(blocked, name="small", grass=grass), tmp_path / "small.map"))
    case = Scenario("pass", grid, (AgentSpec((1, 1), (18, 7)), AgentSpec((18, 1), (1, 7))),
                    Footprint.preset("square-3"), 0.0, 8)
    evaluate("dstar", [case]).write(tmp_path)
    data = json.loads((tmp_path / "trajectories.json").read_text())
    data["cases"][0]["map"] = "small.map"
    (tmp_path / "trajectories.json").write_text(json.dumps(data))
    html = viewer.write_viewer(tmp_path / "trajectories.json")
    shown = viewer.embedded_data(html.read_text())["cases"][0]
    assert all(a["zone"] is None and len({json.dumps(b) for b in a["body"]}) == 1 for a in shown["agents"])
    browser()
    tick = 3
    left, top, scale = transform(viewer.dump_dom(html, tick, scale=10))
    pixels = np.asarray(Image.open(viewer.screenshot(html, tmp_path / "shot.png", tick, scale=10)).convert("RGB"))
    for a in shown["agents"]:
        assert (colour_at(pixels, left, top, scale, a["x"][tick] + 0.5, a["y"][tick] + 0.5) == rgb(a["colour"])).all()
    colours = viewer.embedded_data(html.read_text())["colours"]
    assert (colour_at(pixels, left, top, scale, 10.5, 4.5) == rgb(colours[1])).all()
    assert (colour_at(pixels, left, top, scale, 9.5, 0.5) == rgb(colours[2])).all()


@pytest.mark.slow
def test_the_page_shows_the_clicked_agents_metrics_so_far(run, page):
    browser()
    _, data = page
    a = data["cases"][1]["agents"][0]
    tick = int(np.argmax(np.array(a["waiting"]) > 0))  # the first tick with some Waiting
    dom = viewer.dump_dom(run / "view.html", tick, case=1, agent=a["id"])
    cell = lambda label: re.search(rf"<td>{label}</td><td>([^<]*)</td>", dom).group(1)  # noqa: E731
    assert cell("tick") == str(tick) and cell("action") == a["actions"][tick]
    assert cell("Waiting so far") == str(a["waiting"][tick]) != "0"
    assert float(cell("Added so far")) == pytest.approx(a["added"][tick], abs=1e-3)
    assert f"tick {tick} / {data['cases'][1]['ticks'] - 1}" in dom


@pytest.mark.slow
def test_a_full_playback_is_timed_in_the_page(run):
    browser()
    dom = viewer.dump_dom(run / "view.html", 0, case=1, bench=1)
    frame = re.search(r'data-frame-ms="([0-9.]+)"', dom)
    assert frame is not None and float(frame.group(1)) > 0


@pytest.mark.slow
def test_play_advances_at_the_chosen_speed_and_stops_at_the_end(run, page):
    browser()
    _, data = page
    last = data["cases"][1]["ticks"] - 1
    shown = lambda dom: int(re.search(r'id="tick">tick (\d+) /', dom).group(1))  # noqa: E731
    # Virtual time: the page's clock runs 2 s whatever the machine's load; 50 ticks/s is 100 ticks.
    playing = viewer.dump_dom(run / "view.html", 5, case=1, wait_ms=2000, play=1, speed=50)
    assert 5 + 60 <= shown(playing) <= 5 + 140 and "pause" in re.search(r'id="play"[^>]*>([^<]*)<', playing).group(1)
    assert shown(viewer.dump_dom(run / "view.html", 5, case=1)) == 5, "paused without play=1"
    done = viewer.dump_dom(run / "view.html", last - 30, case=1, wait_ms=3000, play=1, speed=120)
    assert shown(done) == last and "play" in re.search(r'id="play"[^>]*>([^<]*)<', done).group(1)


@pytest.mark.slow
def test_names_cannot_break_the_page(run, tmp_path):
    data = json.loads((run / "trajectories.json").read_text())
    odd = '</script><script>alert(1)</script> {{TITLE}} {{DATA}} "&'
    data["cases"][0]["name"] = odd
    data["cases"][0]["agents"][0]["id"] = odd
    (tmp_path / "trajectories.json").write_text(json.dumps(data))
    html = viewer.write_viewer(tmp_path / "trajectories.json").read_text()
    assert html.count("<script") == 2 and "alert(1)</script>" not in html
    shown = viewer.embedded_data(html)["cases"][0]
    assert shown["name"] == odd and shown["agents"][0]["id"] == odd


@pytest.mark.slow
def test_the_browser_switches_to_a_new_guide_path_at_its_tick(run, tmp_path):
    """Agent 0 is given agent 1's guide path from tick 10 on: before it, agent 0's own guide
    path is drawn; after it, the map is empty where that path ran."""
    browser()
    data = json.loads((run / "trajectories.json").read_text())
    case = data["cases"][0]
    zero, one = case["agents"][0], case["agents"][1]
    zero["guides"] = [{"tick": 0, "path": zero["guide_path"]}, {"tick": 10, "path": one["guide_path"]}]
    (tmp_path / "trajectories.json").write_text(json.dumps(data))
    html = viewer.write_viewer(tmp_path / "trajectories.json", case=0)
    hide, size = {"scale": 3, "trails": 0, "goals": 0}, (1100, 700)
    left, top, scale = transform(viewer.dump_dom(html, 5, 0, size, **hide))
    free = rgb(viewer.embedded_data(html.read_text())["colours"][0])
    away = [shapely.LineString(np.array(one["guide_path"]) + 0.5)]
    for tick in (5, 20):
        away += [shapely.Polygon(plots._placed(a, *a["states"][tick][1:])).buffer(case["safety_distance"])
                 for a in case["agents"]]
    places = [(x + 0.5, y + 0.5) for x, y in zero["guide_path"][::4]
              if min(s.distance(shapely.Point(x + 0.5, y + 0.5)) for s in away) > 3]
    assert len(places) >= 5
    for tick, drawn in ((5, True), (20, False)):
        pixels = np.asarray(Image.open(viewer.screenshot(html, tmp_path / f"{tick}.png", tick, 0, size, **hide))
                            .convert("RGB")).astype(int)
        for x, y in places:
            px, py = int(left + scale * x), int(top + scale * y)
            window = pixels[py - 2:py + 3, px - 2:px + 3]  # the dashes leave gaps of 3 pixels
            changed = (np.abs(window - free).max(axis=2) > 30).any()
            assert changed == drawn, f"tick {tick}: agent 0's first guide path at ({x}, {y})"



# --- Clicks and keys, by the DevTools protocol over a pipe -------------------------------------

class Browser:
    """A headless Chromium on one page, driven by the DevTools protocol on its pipe (file
    descriptors 3 and 4 of the browser; each message JSON ended by a NUL byte)."""

    def __init__(self, url: str, size=(1100, 700)):
        self.profile = tempfile.TemporaryDirectory(prefix="mappohr-test-chromium-")
        commands, self.commands = os.pipe()
        self.answers, answers = os.pipe()

        def at_3_and_4():  # in the child: the pipe ends where Chromium looks for them
            high = [fcntl.fcntl(fd, fcntl.F_DUPFD, 10) for fd in (commands, answers)]
            os.dup2(high[0], 3)
            os.dup2(high[1], 4)

        self.process = subprocess.Popen(
            [viewer.find_chromium(), "--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
             "--disable-background-networking", "--disable-component-update", "--disable-sync", "--hide-scrollbars",
             "--force-device-scale-factor=1", "--remote-debugging-pipe", f"--user-data-dir={self.profile.name}",
             f"--window-size={size[0]},{size[1]}", "about:blank"],
            preexec_fn=at_3_and_4, close_fds=False, start_new_session=True,
            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        os.close(commands)
        os.close(answers)
        self.received, self.count, self.session = b"", 0, None
        target = self.send("Target.createTarget", url="about:blank")["targetId"]
        self.session = self.send("Target.attachToTarget", targetId=target, flatten=True)["sessionId"]
        self.send("Page.enable")
        self.send("Page.navigate", url=url)
        self.wait_for("Page.loadEventFired")

    def _message(self) -> dict:
        while b"\0" not in self.received:
            chunk = os.read(self.answers, 1 << 16)
            assert chunk, "the browser closed its pipe"
            self.received += chunk
        raw, self.received = self.received.split(b"\0", 1)
        return json.loads(raw)

    def send(self, method: str, **params):
        """Send one command; its result."""
        self.count += 1
        message = {"id": self.count, "method": method, "params": params}
        if self.session:
            message["sessionId"] = self.session
        os.write(self.commands, json.dumps(message).encode() + b"\0")
        while (answer := self._message()).get("id") != self.count:
            pass
        assert "error" not in answer, answer["error"]
        return answer["result"]

    def wait_for(self, event: str) -> None:
        while self._message().get("method") != event:
            pass

    def js(self, expression: str):
        """The value of a JavaScript expression in the page."""
        return self.send("Runtime.evaluate", expression=expression, returnByValue=True)["result"].get("value")

    def click(self, x: float, y: float) -> None:
        for kind in ("mousePressed", "mouseReleased"):
            self.send("Input.dispatchMouseEvent", type=kind, x=x, y=y, button="left", clickCount=1)

    def key(self, key: str, code: str, keycode: int) -> None:
        for kind in ("keyDown", "keyUp"):
            self.send("Input.dispatchKeyEvent", type=kind, key=key, code=code, windowsVirtualKeyCode=keycode)

    def close(self) -> None:
        os.killpg(self.process.pid, signal.SIGTERM)  # the browser and the helpers it started, only
        self.process.wait()
        os.close(self.commands)
        os.close(self.answers)
        self.profile.cleanup()


@pytest.mark.slow
def test_clicking_an_agent_shows_it_and_keys_step_and_play(run, page):
    browser()
    _, data = page
    shown = data["cases"][1]
    tick = 40
    b = Browser(viewer.page_url(run / "view.html", tick, 1, scale=3))
    try:
        left, top, scale = (float(b.js(f"document.body.dataset.{k}")) for k in ("left", "top", "scale"))
        heading = lambda: b.js("document.querySelector('#agent h2').textContent")  # noqa: E731
        for a in shown["agents"]:
            b.click(left + scale * (a["x"][tick] + 0.5), top + scale * (a["y"][tick] + 0.5))
            assert heading() == f"agent {a['id']}"
            rows = b.js("Object.fromEntries([...document.querySelectorAll('#agent tr')].map("
                        "(r) => [r.cells[0].textContent, r.cells[1].textContent]))")
            assert rows["Waiting so far"] == str(a["waiting"][tick]) and rows["action"] == a["actions"][tick]
        b.click(left + 2, top + 2)  # a corner of the map, far from everyone
        assert heading() == "Agent"
        b.key("ArrowRight", "ArrowRight", 39)
        b.key("ArrowRight", "ArrowRight", 39)
        b.key("ArrowLeft", "ArrowLeft", 37)
        assert b.js("document.getElementById('tick').textContent").startswith(f"tick {tick + 1} /")
        assert b.js("location.hash") == f"#case=1&tick={tick + 1}&scale=3", "the address follows"
        b.key(" ", "Space", 32)
        assert "pause" in b.js("document.getElementById('play').textContent")
        b.js("document.getElementById('case').value = 0; document.getElementById('case').dispatchEvent(new Event('change'))")
        assert "play" in b.js("document.getElementById('play').textContent"), "a new case opens paused"
        assert b.js("document.querySelector('#summary h2').textContent") == f"Case {data['cases'][0]['name']}"
    finally:
        b.close()


@pytest.mark.slow
def test_a_true_scale_airport_shows_grass_buildings_and_the_names_of_its_gates_and_runways(tmp_path):
    from mappohr import load_cases
    from mappohr.maps.places import load_places

    evaluate("pibt", load_cases("lax-5m-dep-8")[:1]).write(tmp_path)
    html = viewer.write_viewer(tmp_path / "trajectories.json")
    data = viewer.embedded_data(html.read_text())
    grid = data["maps"][0]
    places = load_places(load_map("lax-5m").path)
    gate = next(p for p in places.data["gates"] if p["name"] == "21")
    assert ["21", *gate["cell"]] in grid["places"] and ["24R", *places.resolve("runway:24R").cell] in grid["places"]
    assert set(grid["kinds"]) == {0, 1, 2}  # pavement, obstacles and grass
    browser()
    size = (1800, 900)  # the whole map at one pixel per cell, beside the panel
    left, top, scale = transform(viewer.dump_dom(html, 0, size=size, scale=1))
    shots = [np.asarray(Image.open(viewer.screenshot(html, tmp_path / f"{on}.png", 0, size=size, scale=1, places=on))
                        .convert("RGB")).astype(int) for on in (1, 0)]
    x, y = int(left + scale * (gate["cell"][0] + 0.5)), int(top + scale * (gate["cell"][1] + 0.5))
    label = (slice(y - 6, y + 6), slice(x - 10, x + 10))
    assert np.abs(shots[0][label] - shots[1][label]).max() > 60  # the name is written there, and only with places
