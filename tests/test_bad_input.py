"""Bad input on the command line: every bounded flag of every command, probed with values it
must refuse, answers with one line naming the flag and exits 2 (no traceback, no work done)."""

import argparse

import pytest

from mappohr.cli import build_parser, main


def commands(parser: argparse.ArgumentParser, path=()):
    """(argv prefix, parser) of every command that runs, sub-commands included."""
    subparsers = [a for a in parser._actions if isinstance(a, argparse._SubParsersAction)]
    if not subparsers:
        yield path, parser
    for group in subparsers:
        for name, sub in group.choices.items():
            yield from commands(sub, (*path, name))


def bad_values(kind, low, high, open_below):
    """Values outside [low, high] (or (low, high]), non-finite ones and junk."""
    values = ["nan", "inf", "-inf", "abc", "", str(kind(high) * 10 + 1), str(kind(low) - 1)]
    if open_below:
        values.append(str(kind(low)))
    if kind is int:
        values.append("1.5")
    return values


PROBES = [(list(path), action.option_strings[-1], value)
          for path, parser in commands(build_parser())
          for action in parser._actions if hasattr(action.type, "bounds")
          for value in bad_values(*action.type.bounds)]


def train_probes():
    """train checks its flags and every ``--set NAME=VALUE`` against the settings' own ranges
    (learn/config.py, shared with the library): probe each bounded setting both ways."""
    from mappohr.cli.train import FLAGS
    from mappohr.learn.config import MADDPGSettings, TrainSettings

    probes = []
    for algo, kind in (("mappohr", TrainSettings), ("maddpg", MADDPGSettings)):
        for name, bound in kind.BOUNDS.items():
            integer = isinstance(bound.low, int) and isinstance(bound.high, int)
            values = ["nan", "inf", str(bound.high * 10 + 1), str(bound.low - 1)] + (["0.5"] if integer else [])
            for value in values:
                probes.append((["train", "--algo", algo], f"--set {name}", f"{name}={value}"))
                if name in FLAGS and algo == "mappohr":
                    probes.append((["train"], FLAGS[name], value))
    return probes


TRAIN_PROBES = train_probes()


def test_every_numeric_flag_is_bounded():
    raw = [f"{' '.join(path)} {action.option_strings[-1]}" for path, parser in commands(build_parser())
           for action in parser._actions if action.type in (int, float) and not action.choices
           and path != ("train",)]  # train checks its settings' own ranges: TRAIN_PROBES
    assert raw == [], "numeric flags without bounds (use command.bounded)"
    assert len(PROBES) + len(TRAIN_PROBES) >= 300


@pytest.mark.parametrize("path, flag, value", PROBES, ids=[f"{' '.join(p)} {f}={v!r}" for p, f, v in PROBES])
def test_a_bounded_flag_refuses_a_bad_value_in_one_line(path, flag, value, capsys):
    assert main([*path, f"{flag}={value}"]) == 2
    out, err = capsys.readouterr()
    assert out == ""
    assert err.count("\n") == 1 and flag in err and "expected" in err and "Traceback" not in err


@pytest.mark.slow
@pytest.mark.parametrize("path, flag, value", TRAIN_PROBES, ids=[f"{' '.join(p)} {f}={v!r}" for p, f, v in TRAIN_PROBES])
def test_train_refuses_a_setting_out_of_range_in_one_line(path, flag, value, tmp_path, capsys):
    out = tmp_path / "run"
    argv = [*path, "--out", str(out), "--cases", "airport-examples"]
    argv += ["--set", value] if flag.startswith("--set") else [f"{flag}={value}"]
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and flag in err and "Traceback" not in err, err
    assert not out.exists()


# --- Trajectory files: validate, plot, animate and view on broken files -----------------------------

def _mutations():
    """(name, change of a trajectories dict): each makes the file wrong in its own way."""
    def agent0(key, value):
        return lambda d: d["cases"][0]["agents"][0].__setitem__(key, value)

    return [
        ("no cases key", lambda d: d.pop("cases")), ("cases not a list", lambda d: d.__setitem__("cases", 5)),
        ("a case not a dict", lambda d: d["cases"].__setitem__(0, "x")),
        ("no agents", lambda d: d["cases"][0].__setitem__("agents", [])),
        ("agents not a list", lambda d: d["cases"][0].__setitem__("agents", "x")),
        ("no map", lambda d: d["cases"][0].pop("map")), ("map missing", lambda d: d["cases"][0].__setitem__("map", "nope.map")),
        ("map a number", lambda d: d["cases"][0].__setitem__("map", 7)),
        ("d negative", lambda d: d["cases"][0].__setitem__("safety_distance", -5)),
        ("d text", lambda d: d["cases"][0].__setitem__("safety_distance", "far")),
        ("states empty", agent0("states", [])), ("states short rows", agent0("states", [[0, 1]])),
        ("states text", agent0("states", "abc")), ("heading 9", lambda d: d["cases"][0]["agents"][0]["states"][1].__setitem__(3, 9)),
        ("fractional state", lambda d: d["cases"][0]["agents"][0]["states"][1].__setitem__(1, 2.5)),
        ("no polygon", lambda d: d["cases"][0]["agents"][0].pop("polygon")), ("polygon junk", agent0("polygon", [[1]])),
        ("actions missing", lambda d: d["cases"][0]["agents"][0].pop("actions")), ("actions number", agent0("actions", 3)),
        ("guide path junk", agent0("guide_path", "x")), ("no metrics", lambda d: d["cases"][0].pop("metrics")),
        ("turns missing", lambda d: d["cases"][0]["agents"][0].pop("turns")),
    ]


@pytest.fixture(scope="module")
def good_trajectories(tmp_path_factory):
    from mappohr.evaluate import evaluate

    out = tmp_path_factory.mktemp("good")
    evaluate("follow", "airport-examples").write(out)
    return out


def _broken_files(folder, good):
    import json

    data = json.loads((good / "trajectories.json").read_text())
    files = []
    for name, change in _mutations():
        broken = json.loads(json.dumps(data))
        try:
            change(broken)
        except (KeyError, IndexError, TypeError):
            continue
        path = folder / f"{name.replace(' ', '-')}.json"
        path.write_text(json.dumps(broken))
        files.append(path)
    for name, text in (("not-json", "{"), ("a-list", "[1, 2]"), ("empty", ""), ("binary", "\x00\x01")):
        (folder / f"{name}.json").write_text(text)
        files.append(folder / f"{name}.json")
    files += [folder / "missing.json", folder]  # no such file; a folder
    return files


# Wrong for the validator, but nothing a picture needs: plot, animate and view may draw these.
DRAWABLE = {"no-metrics"}

COMMANDS_ON_TRAJECTORIES = {
    "validate": lambda path, out: ["validate", str(path)],
    "plot": lambda path, out: ["plot", str(path), "--out", str(out)],
    "animate": lambda path, out: ["animate", str(path), "--case", "0", "--out", str(out / "a.gif")],
    "view": lambda path, out: ["view", str(path), "--out", str(out / "v.html")],
}


@pytest.mark.slow
@pytest.mark.parametrize("command", list(COMMANDS_ON_TRAJECTORIES))
def test_broken_trajectory_files_give_clear_errors(command, good_trajectories, tmp_path, capsys):
    files = _broken_files(tmp_path, good_trajectories)
    assert len(files) >= 25
    for path in files:
        status = main(COMMANDS_ON_TRAJECTORIES[command](path, tmp_path / "out"))
        out, err = capsys.readouterr()
        if command != "validate" and path.stem in DRAWABLE:
            assert status == 0, f"{command} {path.name}: {err}"
            continue
        assert status != 0, f"{command} {path.name}: accepted"
        assert "Traceback" not in err + out and (err + out).strip(), f"{command} {path.name}: {err}"
        if command != "validate":  # validate prints a report, one line per problem, on stdout
            assert err.count("\n") == 1, f"{command} {path.name}: {err}"


# --- Output paths: a file, or a path under a file, before any work --------------------------

OUTPUTS = {
    "cases generate": ["cases", "generate", "--map", "airport", "--count", "1", "--out"],
    "evaluate": ["evaluate", "--controller", "follow", "--cases", "airport-examples", "--out"],
    "benchmark": ["benchmark", "--controllers", "follow", "--cases", "airport-examples", "--out"],
    "train": ["train", "--cases", "airport-examples", "--steps", "10", "--out"],
    "compare": ["compare", "--algos", "mappohr", "--cases", "airport-train", "--steps", "10", "--out"],
    "demo": ["demo", "--out"],
    "plot-map": ["plot-map", "airport", "--out"],
    "export": ["export", "--out"],
}


@pytest.mark.parametrize("command", list(OUTPUTS))
@pytest.mark.parametrize("where", ["a file", "under a file"])
def test_an_output_path_that_cannot_be_written_is_refused_first(command, where, tmp_path, capsys):
    blocker = tmp_path / "taken"
    blocker.write_text("mine")
    name = "x.onnx" if command == "export" else "x.png"
    target = {"a file": blocker, "under a file": blocker / "sub" / name}[where]
    if command in ("plot-map", "export") and where == "a file":
        target = tmp_path  # they write a file: a folder will not do
    assert main([*OUTPUTS[command], str(target)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "Traceback" not in err, err
    assert blocker.read_text() == "mine"


# --- Files that are not what they claim: binary where text is expected, a log cut short ------

BINARY = bytes(range(256)) * 4  # not UTF-8


@pytest.mark.parametrize("argv", [
    ["plan", "--scen", "{f}"], ["plan", "{f}"], ["check", "{f}"], ["validate", "{f}"], ["plot", "{f}", "--out", "{o}.png"],
    ["plot-map", "{f}", "--out", "{o}.png"], ["evaluate", "--controller", "follow", "--cases", "{f}", "--out", "{o}"],
])
def test_a_binary_file_where_text_is_expected_gets_one_line(argv, tmp_path, capsys):
    """Regression: ``plan --scen`` on a binary file ended in a UnicodeDecodeError traceback."""
    binary = tmp_path / "junk.scen"
    binary.write_bytes(BINARY)
    args = [a.format(f=binary, o=tmp_path / "out") for a in argv]
    if argv[0] in ("plan", "check", "evaluate") and "--scen" not in argv:
        args = [str(binary.rename(tmp_path / "junk.toml")) if a == str(binary) else a for a in args]
    assert main(args) != 0
    out, err = capsys.readouterr()
    assert "Traceback" not in out + err and err.count("\n") == 1 and "junk" in err, err


def test_a_training_log_cut_in_its_last_line_still_plots(tmp_path, capsys):
    """Regression: a log.csv whose last row a killed run cut short ended in a TypeError; the
    cut row is left out (as training leaves it out when it resumes), the rest is drawn."""
    from mappohr.learn.runlog import LOG_COLUMNS

    run = tmp_path / "run"
    run.mkdir()
    rows = [",".join(str(t * 100 if c == "ticks" else 0.5) for c in LOG_COLUMNS) for t in range(1, 6)]
    (run / "log.csv").write_text(",".join(LOG_COLUMNS) + "\n" + "\n".join(rows) + "\n" + rows[0][:3] + "\n")
    assert main(["plot-training", str(run), "--out", str(tmp_path / "t.png")]) == 0, capsys.readouterr().err
    assert (tmp_path / "t.png").stat().st_size > 0
    (run / "log.csv").write_bytes(BINARY)
    assert main(["plot-training", str(run), "--out", str(tmp_path / "t.png")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "log.csv" in err, err
