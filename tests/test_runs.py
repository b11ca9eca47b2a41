"""Checkpoints and run folders: every bad file or flag is one line and no traceback; a run folder
is never a mix of two runs, whatever stops the training (a signal, kill -9, a diverged loss)."""

import csv
import os
import re
import signal
import socket
import subprocess
import sys
import time
from dataclasses import replace
from pathlib import Path

import pytest
import torch

from mappohr import load_cases
from mappohr.cli import main
from mappohr.errors import InputError
from mappohr.learn import mappo
from mappohr.learn.checkpoint import DIGEST, digest, export_policy, latest_checkpoint, read
from mappohr.learn.config import MADDPGSettings, SettingError, TrainSettings
from mappohr.learn.maddpg import train_maddpg
from mappohr.learn.mappo import train
from mappohr.learn.networks import RecurrentMLP
from mappohr.learn.registry import shipped_policy
from mappohr.learn.runfolder import RunFolder, Saver

# Three updates (whole episodes of about 150 ticks, the last one cut at 400), a checkpoint after each.
TINY = TrainSettings(steps=400, num_envs=1, ticks_per_update=100, save_every=1, seed=1)


def examples():
    return load_cases("airport-examples")


@pytest.fixture(scope="module")
def trained(tmp_path_factory) -> Path:
    """The last checkpoint of a tiny MAPPOHR run (three updates, one checkpoint each)."""
    return train(TINY, examples(), tmp_path_factory.mktemp("trained") / "run", progress_bar=False)


def rows(folder: Path) -> list[dict]:
    with open(folder / "log.csv", newline="") as handle:
        return list(csv.DictReader(handle))


def one_line_error(argv, capsys) -> str:
    """Run the CLI, expect exit 2 and exactly one line on stderr; return it."""
    assert main(argv) == 2
    err = capsys.readouterr().err
    # evaluate's progress bar may have started: its frames are not error lines
    lines = [line for line in err.splitlines() if line.strip() and not re.search(r"\d+/\d+ \[", line)]
    # (splitlines also splits at the carriage returns with which a progress bar redraws and clears)
    assert len(lines) == 1 and "Traceback" not in err, err
    return lines[0]


def evaluate_line(path, capsys) -> str:
    return one_line_error(["evaluate", "--controller", "mappohr", "--cases", "airport-examples",
                           "--checkpoint", str(path), "--out", str(Path(path).parent / "eval")], capsys)


def rewritten(data: dict, path: Path, keep_digest: bool = True) -> Path:
    """``data`` saved to ``path``, its digest made anew (or left out, as an older version's file)."""
    data = dict(data)
    data.pop(DIGEST, None)
    if keep_digest:
        data[DIGEST] = digest(data)
    torch.save(data, path)
    return path


# --- checkpoints ---------------------------------------------------------------------------------

def test_a_checkpoint_holds_the_digest_of_its_tensors(trained, tmp_path):
    data = read(trained)
    assert data[DIGEST] == digest(data) and len(data[DIGEST]) == 64
    policy = read(export_policy(trained, tmp_path / "policy.pt"))
    assert policy[DIGEST] == digest(policy) and set(policy) >= {"actor", "layout", "settings"}
    assert "critic" not in policy


def test_the_shipped_policy_and_older_files_load_verified(tmp_path):
    from mappohr.control.learned import LearnedController

    data = read(shipped_policy("mappohr"))
    assert data[DIGEST] == digest(data), "re-exported with its digest, its tensors unchanged"
    older = rewritten(data, tmp_path / "older.pt", keep_digest=False)  # as versions before the digest wrote it
    assert DIGEST not in torch.load(older, weights_only=True)
    loaded = LearnedController("mappohr", str(older)).actor.state_dict()
    assert all(torch.equal(loaded[k], data["actor"][k]) for k in data["actor"])


@pytest.mark.parametrize("kind, expected", [
    ("foreign dict", "checkpoint: not a mappohr checkpoint (no settings and no layout)"),
    ("list", "checkpoint: not a mappohr checkpoint (it holds a list, not a dict)"),
    ("tensor", "checkpoint: not a mappohr checkpoint (it holds a Tensor, not a dict)"),
    ("no actor", "checkpoint: it holds no actor"),
    ("other hidden", "checkpoint: actor: mlp.0.weight has shape (128, 71), its layout (observation 71, "
                     "actions 4, hidden 64, agents 2) needs (64, 71)"),
    ("other observation", "checkpoint: it does not fit the environment (observation: checkpoint 76, environment 71)"),
    ("nan weights", "checkpoint: actor/head.weight hold NaN or infinite values"),
    ("nan weights, an older file", "checkpoint: actor/head.weight hold NaN or infinite values"),
    ("flipped bytes", "checkpoint: its tensors do not match their digest (the file is damaged)"),
    ("junk", "checkpoint: not a mappohr checkpoint, or a damaged one"),
    ("code", "checkpoint: it holds objects other than weights and plain data (pathlib.PosixPath) (refused"),
    ("truncated", "checkpoint: not a mappohr checkpoint, or a damaged one"),
])
def test_every_bad_checkpoint_is_one_line_naming_what_differs(kind, expected, trained, tmp_path, capsys):
    data, path = read(trained), tmp_path / "bad.pt"
    if kind == "foreign dict":
        torch.save({"model": {"w": torch.zeros(2)}}, path)
    elif kind == "list":
        torch.save([1, 2, 3], path)
    elif kind == "tensor":
        torch.save(torch.zeros(3), path)
    elif kind == "no actor":
        rewritten({k: v for k, v in data.items() if k != "actor"}, path)
    elif kind == "other hidden":
        rewritten({**data, "layout": {**data["layout"], "hidden": 64}}, path)
    elif kind == "other observation":
        actor = RecurrentMLP(76, 4, 128)
        rewritten({**data, "actor": actor.state_dict(), "layout": {**data["layout"], "observation": 76}}, path)
    elif kind.startswith("nan weights"):
        actor = {k: v.clone() for k, v in data["actor"].items()}
        actor["head.weight"][0, 0] = float("nan")
        rewritten({**data, "actor": actor}, path, keep_digest=kind == "nan weights")
    elif kind == "flipped bytes":
        raw = bytearray(trained.read_bytes())
        at = raw.find(data["actor"]["mlp.2.weight"].numpy().tobytes()[:256])
        assert at > 0, "the tensor's bytes lie in the file as they are"
        raw[at + 1001] ^= 0x10
        path.write_bytes(bytes(raw))
    elif kind == "junk":
        path.write_bytes(b"not a checkpoint at all" * 10)
    elif kind == "code":
        torch.save({"settings": {"algo": "mappohr"}, "layout": {}, "thing": Path("x")}, path)
    elif kind == "truncated":
        path.write_bytes(trained.read_bytes()[:100_000])
    line = evaluate_line(path, capsys)
    assert expected in line and str(path) in line, line
    assert len(line) < 400, "never torch's paragraph"
    with pytest.raises(ValueError, match="checkpoint: "):  # the library says the same
        from mappohr.evaluate import evaluate
        evaluate("mappohr", "airport-examples", checkpoint=str(path))


def test_a_resume_with_another_preset_or_agent_count_is_one_line(trained, tmp_path, capsys):
    from mappohr import load_map
    from mappohr.cases import generate_cases

    run = trained.parent
    line = one_line_error(["train", "--cases", "airport-examples", "--out", str(run), "--resume", "--preset",
                           "paper", "--steps", "500", "--quiet"], capsys)
    assert line == (f"{trained}: checkpoint: trained with preset fast, optimizer adam; this run has preset "
                    "paper, optimizer rmsprop (resume with the same settings)")
    four = generate_cases(load_map("airport"), 4, 1, 0.0, seed=3)
    with pytest.raises(InputError, match=r"does not fit the environment \(agents: checkpoint 2, environment 4\)"):
        train(replace(TINY, steps=500), four, run, resume=True, progress_bar=False)
    assert latest_checkpoint(run) == trained, "nothing was written"


def test_maddpg_checks_the_same(tmp_path):
    from mappohr import load_map
    from mappohr.cases import generate_cases

    settings = MADDPGSettings(steps=103, num_envs=4, log_every=50, warmup=50, batch=16, update_every=8)
    last = train_maddpg(settings, examples(), tmp_path, progress_bar=False)
    assert last.name == "checkpoint-0000000103.pt", "--steps exactly"
    assert [int(r["ticks"]) for r in rows(tmp_path)] == [52, 103]
    four = generate_cases(load_map("airport"), 4, 1, 0.0, seed=3)
    with pytest.raises(InputError, match="agents: checkpoint 2, environment 4"):
        train_maddpg(replace(settings, steps=200), four, tmp_path, resume=True, progress_bar=False)
    with pytest.raises(InputError, match="trained with hidden 128; this run has hidden 32"):
        train_maddpg(replace(settings, steps=200, hidden=32), examples(), tmp_path, resume=True, progress_bar=False)


# --- settings and flags --------------------------------------------------------------------------

@pytest.mark.parametrize("flags, expected", [
    (["--steps", "-100"], "--steps: must be an integer in [0, 10_000_000_000], got -100"),
    (["--lr", "inf"], "--lr: must be a finite number in (0, 1], got inf"),
    (["--entropy", "nan"], "--entropy: must be a finite number in [0, 10], got nan"),
    (["--num-envs", "100000"], "--num-envs: must be an integer in [1, 64], got 100000"),
    (["--seed", "-1"], "--seed: must be an integer in [0, 4_294_967_295], got -1"),
    (["--set", "lr=1e30"], "--set lr: must be a finite number in (0, 1], got 1e+30"),
    (["--set", "gamma=nan"], "--set gamma: must be a finite number in (0, 1], got nan"),
    (["--set", "ticks_per_update=0"], "--set ticks_per_update: must be an integer in [1, 10_000_000], got 0"),
    (["--set", "save_seconds=-1"], "--set save_seconds: must be a finite number in (0, 86400], got -1.0"),
    (["--set", "tick_limit=abc"], "--set tick_limit: must be an integer, got 'abc'"),
    (["--set", "anneal=maybe"], "--set anneal: must be true or false, got 'maybe'"),
    (["--set", "optimizer=sgd"], "--set optimizer: must be one of adam, rmsprop, got 'sgd'"),
    (["--set", "colour=red"], "--set colour: not a setting of TrainSettings"),
    (["--set", "lr"], "--set: expected NAME=VALUE, got 'lr'"),
    (["--set", "steps=5", "--steps", "6"], "--set steps: given twice (also --steps)"),
    (["--resume", "--force"], "--force: not with --resume"),
    (["--algo", "maddpg", "--preset", "paper"], "--preset: maddpg has the presets fast, not 'paper'"),
    (["--algo", "maddpg", "--entropy", "0.1"], "--entropy: maddpg takes no such setting (MAPPO's only)"),
    (["--algo", "maddpg", "--set", "buffer=100000000"], "--set buffer: must be an integer in [1, 2_000_000]"),
])
def test_every_train_flag_is_checked_in_one_line(flags, expected, tmp_path, capsys):
    line = one_line_error(["train", "--cases", "airport-examples", "--out", str(tmp_path / "run"), "--quiet",
                           *flags], capsys)
    assert line.startswith(expected), line
    assert not (tmp_path / "run").exists(), "nothing written"


def test_settings_check_their_ranges_in_the_library():
    with pytest.raises(SettingError, match=r"num_envs: must be an integer in \[1, 64\], got 65"):
        TrainSettings(num_envs=65)
    with pytest.raises(SettingError, match="clip"):
        TrainSettings.preset_settings("fast", clip=float("inf"))
    assert TrainSettings(tick_limit=None).tick_limit is None and TrainSettings(steps=0).steps == 0


def test_set_overrides_reach_the_checkpoint(tmp_path, capsys):
    out = tmp_path / "run"
    assert main(["train", "--cases", "airport-examples", "--out", str(out), "--quiet", "--steps", "150",
                 "--num-envs", "1", "--set", "ticks_per_update=50", "--set", "hidden=16", "--set",
                 "tick_limit=none"]) == 0
    settings = read(latest_checkpoint(out))["settings"]
    assert settings["ticks_per_update"] == 50 and settings["hidden"] == 16 and settings["tick_limit"] is None


def test_steps_are_honoured_exactly(tmp_path):
    last = train(replace(TINY, steps=333, ticks_per_update=200), examples(), tmp_path, progress_bar=False)
    assert last.name == "checkpoint-0000000333.pt" and read(last)["progress"]["ticks"] == 333
    assert int(rows(tmp_path)[-1]["ticks"]) == 333


# --- run folders ---------------------------------------------------------------------------------

def test_a_new_run_into_a_folder_of_another_is_refused_and_force_starts_over(trained, tmp_path, capsys):
    run = tmp_path / "run"
    train(TINY, examples(), run, progress_bar=False)
    (run / "notes.txt").write_text("mine")
    (run / "tensorboard" / "mine.txt").write_text("mine too")
    argv = ["train", "--cases", "airport-examples", "--out", str(run), "--quiet", "--steps", "100",
            "--num-envs", "1", "--set", "ticks_per_update=100"]
    line = one_line_error(argv, capsys)
    assert line.startswith(f"{run}: holds another run (") and "--resume" in line and "--force" in line
    assert latest_checkpoint(run).name == "checkpoint-0000000400.pt", "nothing lost"
    assert main(argv + ["--force"]) == 0
    assert [p.name for p in sorted(run.glob("checkpoint-*.pt"))] == ["checkpoint-0000000100.pt"]
    assert [int(r["ticks"]) for r in rows(run)] == [100]
    assert (run / "notes.txt").read_text() == "mine" and (run / "tensorboard" / "mine.txt").exists()
    assert len(list((run / "tensorboard").glob("events.out.tfevents.*"))) == 1, "the old run's events are gone"


@pytest.mark.slow
def test_log_is_trimmed_to_the_checkpoint_on_resume(tmp_path):
    run = tmp_path / "run"
    train(replace(TINY, steps=700), examples(), run, progress_bar=False)
    before = rows(run)
    assert len(before) == len(list(run.glob("checkpoint-*.pt"))) >= 4
    # As if killed after the last rows were logged but before their checkpoints were written:
    for path in sorted(run.glob("checkpoint-*.pt"))[-2:]:
        path.unlink()
    with open(run / "log.csv", "a") as handle:
        handle.write("999999,1,2")  # and half a row from an older version
    kept = read(latest_checkpoint(run))["progress"]["ticks"]
    train(replace(TINY, steps=900), examples(), run, resume=True, progress_bar=False)
    after = [int(r["ticks"]) for r in rows(run)]
    assert after == sorted(set(after)) and after[-1] == 900 and kept in after, after
    assert rows(run)[:len([r for r in before if int(r["ticks"]) <= kept])] == \
        [r for r in before if int(r["ticks"]) <= kept]


def test_a_locked_folder_is_refused_and_a_stale_lock_taken_over(tmp_path, capsys):
    run = tmp_path / "run"
    run.mkdir()
    host = socket.gethostname()
    (run / ".lock").write_text(f"{os.getpid()} {host}\n")  # a live process: this one
    with pytest.raises(InputError, match=re.escape(f"another training (process {os.getpid()} on {host}) is writing")):
        train(TINY, examples(), run, progress_bar=False)
    (run / ".lock").write_text("1 elsewhere.example\n")  # another host: it cannot be checked, so it holds
    with pytest.raises(InputError, match="elsewhere.example"):
        train(TINY, examples(), run, progress_bar=False)
    gone = subprocess.Popen([sys.executable, "-c", "pass"])
    gone.wait()
    (run / ".lock").write_text(f"{gone.pid} {host}\n")
    capsys.readouterr()
    train(replace(TINY, steps=100), examples(), run, progress_bar=False)
    assert f"process {gone.pid} is gone; its stale lock is taken over" in capsys.readouterr().err
    assert not (run / ".lock").exists(), "released at the end"


def test_the_lock_is_held_while_the_run_lasts(tmp_path):
    with RunFolder(tmp_path / "run") as folder:
        assert (tmp_path / "run" / ".lock").read_text().split() == [str(os.getpid()), socket.gethostname()]
        with pytest.raises(InputError, match="another training"):
            RunFolder(tmp_path / "run", resume=True).__enter__()
        assert folder.held
    assert not (tmp_path / "run" / ".lock").exists()


def test_stale_temporary_files_are_removed_and_nothing_else(tmp_path):
    run = tmp_path / "run"
    train(replace(TINY, steps=100), examples(), run, progress_bar=False)
    ours = [run / ".checkpoint-0000000200.pt.k2j3h4.tmp", run / ".log.csv.abc_12.tmp"]
    theirs = [run / "notes.tmp", run / ".mine.x.tmp"]
    for path in ours + theirs:
        path.write_bytes(b"")
    train(replace(TINY, steps=200), examples(), run, resume=True, progress_bar=False)
    assert not any(p.exists() for p in ours) and all(p.exists() for p in theirs)


def test_a_checkpoint_every_few_updates_and_every_few_seconds(tmp_path):
    ticks = [0.0]
    saved = []
    saver = Saver(lambda: saved.append(ticks[0]) or Path("x"), every=4, seconds=60.0, clock=lambda: ticks[0])
    for update in range(1, 9):
        ticks[0] += 25.0  # each update takes 25 s of the fake clock
        saver.maybe(update)
    assert saved == [75.0, 100.0, 175.0, 200.0], "60 s after the start, update 4, 60 s later, update 8"
    # A real run with a tiny interval saves after every update, whatever save_every says.
    train(replace(TINY, save_every=1000, save_seconds=1e-9), examples(), tmp_path / "a", progress_bar=False)
    assert len(list((tmp_path / "a").glob("checkpoint-*.pt"))) == 3
    train(replace(TINY, save_every=1000, save_seconds=86_400.0), examples(), tmp_path / "b", progress_bar=False)
    assert [p.name for p in (tmp_path / "b").glob("checkpoint-*.pt")] == ["checkpoint-0000000400.pt"]


def test_a_non_finite_loss_stops_with_the_last_good_checkpoint(tmp_path, monkeypatch):
    real, calls = mappo.collect, []

    def poisoned(slots, learner, *args, **kwargs):  # the third update's critic turns NaN
        result = real(slots, learner, *args, **kwargs)
        calls.append(1)
        if len(calls) == 3:
            with torch.no_grad():
                learner.critic.head.weight.fill_(float("nan"))
        return result
    monkeypatch.setattr(mappo, "collect", poisoned)
    run = tmp_path / "run"
    with pytest.raises(mappo.NonFiniteWeights, match=r"training stopped at tick \d+: the value loss is nan "
                                                     r"\(try a smaller --lr\); the last good checkpoint is .*0304\.pt"):
        train(replace(TINY, steps=600), examples(), run, progress_bar=False)
    assert latest_checkpoint(run).name == "checkpoint-0000000304.pt"
    assert read(latest_checkpoint(run))["progress"]["ticks"] == 304, "it loads: finite, its digest intact"
    assert not (run / ".lock").exists()


def test_the_cli_says_a_diverged_run_in_one_line(tmp_path, monkeypatch, capsys):
    real = mappo.update

    def diverging(learner, *args, **kwargs):  # the second update's losses turn NaN
        if learner.actor_optimizer.state and not hasattr(learner, "poisoned"):
            learner.poisoned = True
            with torch.no_grad():
                learner.actor.head.bias.fill_(float("inf"))
        return real(learner, *args, **kwargs)
    monkeypatch.setattr(mappo, "update", diverging)
    run = tmp_path / "run"
    assert main(["train", "--cases", "airport-examples", "--out", str(run), "--quiet", "--steps", "400",
                 "--num-envs", "1", "--set", "ticks_per_update=100", "--set", "save_every=1"]) == 1
    lines = capsys.readouterr().err.strip().splitlines()
    assert len(lines) == 1 and re.match(r"training stopped at tick \d+: the policy loss is nan", lines[0]), lines
    assert lines[0].endswith(f"the last good checkpoint is {run / 'checkpoint-0000000152.pt'}")
    assert [p.name for p in run.glob("checkpoint-*.pt")] == ["checkpoint-0000000152.pt"]
    # A resume diverges at its first update (the patch poisons it too) and names the file it started from.
    assert main(["train", "--cases", "airport-examples", "--out", str(run), "--quiet", "--steps", "400",
                 "--num-envs", "1", "--set", "ticks_per_update=100", "--set", "save_every=1", "--resume"]) == 1
    assert capsys.readouterr().err.strip().endswith(f"the last good checkpoint is {run / 'checkpoint-0000000152.pt'}")
    assert [int(r["ticks"]) for r in rows(run)] == [152], "the log trimmed back to it"


# --- real processes: SIGTERM and kill -9 ---------------------------------------------------------

def start(run: Path) -> subprocess.Popen:
    """A real ``mappohr train`` of many small updates, its output in run/../stderr."""
    env = {**os.environ, "PYTHONPATH": str(Path(__file__).parents[1] / "src")}
    argv = [sys.executable, "-m", "mappohr", "train", "--cases", "airport-examples", "--steps", "1000000",
            "--num-envs", "1", "--set", "ticks_per_update=50", "--set", "epochs=1", "--set", "hidden=16",
            "--set", "save_every=2", "--out", str(run), "--quiet"]
    return subprocess.Popen(argv, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


def wait_for_rows(run: Path, process: subprocess.Popen, count: int) -> None:
    deadline = time.monotonic() + 300
    while time.monotonic() < deadline and process.poll() is None:
        if (run / "log.csv").exists() and len(rows(run)) >= count:
            return
        time.sleep(0.2)
    process.kill()
    pytest.fail(f"no {count} log rows: {process.communicate()}")


def consistent(run: Path) -> int:
    """Every checkpoint loads; the log's rows rise; no lock or temporary file is left; the
    last checkpoint's tick."""
    last = read(latest_checkpoint(run))["progress"]["ticks"]
    for path in run.glob("checkpoint-*.pt"):
        read(path)
    ticks = [int(r["ticks"]) for r in rows(run)]
    assert ticks == sorted(set(ticks)), ticks
    assert not list(run.glob(".*.tmp"))
    return last


@pytest.mark.slow
def test_sigterm_saves_like_ctrl_c(tmp_path):
    run = tmp_path / "run"
    process = start(run)
    wait_for_rows(run, process, 1)
    process.send_signal(signal.SIGTERM)
    out, err = process.communicate(timeout=300)
    assert process.returncode == 143, err
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("stopped by SIGTERM at tick ") and "--resume" in lines[0], err
    last = consistent(run)
    assert int(rows(run)[-1]["ticks"]) == last, "the log ends at the checkpoint"
    assert not (run / ".lock").exists()


@pytest.mark.slow
def test_kill_9_leaves_a_run_that_resumes(tmp_path, capsys):
    run = tmp_path / "run"
    process = start(run)
    wait_for_rows(run, process, 3)
    process.kill()
    process.communicate()
    last = read(latest_checkpoint(run))["progress"]["ticks"]
    assert (run / ".lock").exists(), "kill -9 leaves its lock"
    assert main(["train", "--cases", "airport-examples", "--steps", str(last + 100), "--num-envs", "1",
                 "--set", "ticks_per_update=50", "--set", "epochs=1", "--set", "hidden=16", "--out", str(run),
                 "--resume", "--quiet"]) == 0
    assert "stale lock is taken over" in capsys.readouterr().err
    assert consistent(run) == last + 100
    assert not (run / ".lock").exists()
