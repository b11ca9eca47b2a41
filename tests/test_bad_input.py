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


@pytest.mark.parametrize("path, flag, value", TRAIN_PROBES, ids=[f"{' '.join(p)} {f}={v!r}" for p, f, v in TRAIN_PROBES])
def test_train_refuses_a_setting_out_of_range_in_one_line(path, flag, value, tmp_path, capsys):
    out = tmp_path / "run"
    argv = [*path, "--out", str(out), "--cases", "airport-examples"]
    argv += ["--set", value] if flag.startswith("--set") else [f"{flag}={value}"]
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and flag in err and "Traceback" not in err, err
    assert not out.exists()
