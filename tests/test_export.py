"""ONNX export (``mappohr export``) and the runner that plays it without torch (mappohr.control.onnx):
onnxruntime takes the torch actor's greedy actions on observations, masks and GRU states recorded
from real episodes; whole episodes are the same; the runner imports no torch; bad input is one line."""

import errno
import re
import subprocess
import sys
import textwrap

import numpy as np
import onnx
import pytest
import torch

from mappohr import load_cases, make_env
from mappohr.cli import main
from mappohr.control.learned import LearnedController
from mappohr.control.onnx import FORMAT, INPUTS, OUTPUTS, OnnxController, OnnxPolicy, read_metadata
from mappohr.control.registry import make_controller
from mappohr.errors import InputError
from mappohr.evaluate import run_case
from mappohr.learn.checkpoint import read
from mappohr.control.export import ActorStep, check_export, export_onnx
from mappohr.learn.registry import shipped_policy, train_algo

# Cases of 2, 4 and 8 agents: the shared actor (K = 1) fits any number of agents.
CASES = (("airport-test", 10), ("airport-4", 10), ("airport-8", 5))


@pytest.fixture(scope="module")
def exported(tmp_path_factory):
    """The shipped MAPPOHR policy, exported by the command line."""
    out = tmp_path_factory.mktemp("export") / "actor.onnx"
    assert main(["export", "--out", str(out)]) == 0
    return out


def record(controller: LearnedController, cases, seed: int = 0) -> list[tuple]:
    """(observation, mask, GRU state before, action taken) of every decision of the torch
    controller over ``cases``: the inputs the exported graph must answer as torch did."""
    env = make_env(cases, **controller.settings)
    rows = []
    for case in range(len(cases)):
        observations, infos = env.reset(seed=seed + case, options={"case": case})
        controller.reset(env, seed + case)
        while env.agents:
            deciding = [(i, a) for i, a in enumerate(env.possible_agents) if a in env.agents and infos[a]["decision"]]
            before = controller.hidden.copy()
            actions = controller.act(env, observations, infos)
            rows += [(observations[a]["observation"], observations[a]["action_mask"], before[i], actions[a])
                     for i, a in deciding]
            observations, _, _, _, infos = env.step(actions)
    return rows


@pytest.fixture(scope="module")
def recorded():
    """At least 1,000 real decisions of the shipped policy, some with a forbidden action."""
    controller = LearnedController("mappohr")
    rows = [row for suite, count in CASES for row in record(controller, load_cases(suite)[:count])]
    observation, mask, hidden, action = (np.stack(column) for column in zip(*rows))
    assert len(rows) >= 1000 and (mask == 0).any() and np.abs(hidden).max() > 0.1
    return controller.actor, observation, mask, hidden, action


@pytest.mark.slow
def test_onnxruntime_takes_the_torch_actors_actions_on_recorded_decisions(exported, recorded):
    actor, observation, mask, hidden, action = recorded
    with torch.no_grad():
        logits, _, hidden_out = (t.numpy() for t in ActorStep(actor)(*map(torch.from_numpy, (observation, mask, hidden))))
    policy = OnnxPolicy(exported)
    # Batches of several sizes: the batch axis is dynamic, and rows must not leak into each other.
    got = [policy.step(observation[i:j], mask[i:j], hidden[i:j]) for i, j in ((0, 1), (1, 8), (8, len(action)))]
    got_logits, got_action, got_hidden = (np.concatenate(part) for part in zip(*got))
    assert got_action.dtype == np.int64 and np.array_equal(got_action, action)  # what the torch controller did
    assert np.abs(got_logits - logits).max() <= 1e-5 and np.abs(got_hidden - hidden_out).max() <= 1e-5
    assert (got_logits[mask == 0] == -1e9).all()


def comparable(episode) -> tuple:
    """What two controllers playing the same actor must share: every metric but the wall times
    (planning, and so total, count the Replans' seconds), and the trajectories."""
    metrics = {k: v for k, v in episode.metrics.row().items() if k not in ("controller", "planning", "total")}
    agents = [{k: agent[k] for k in ("states", "actions", "reached_goal", "collided", "stopped")}
              for agent in episode.record["agents"]]
    return metrics, agents, episode.facts["reason"]


def test_an_episode_of_the_onnx_runner_is_the_torch_controllers(exported):
    torch_controller, onnx_controller = LearnedController("mappohr"), make_controller("onnx", checkpoint=str(exported))
    assert onnx_controller.name == "onnx" and onnx_controller.settings == torch_controller.settings
    decisions = 0
    for seed, scenario in enumerate(load_cases("airport-test")[1:4] + load_cases("airport-4")[:2]):
        want, got = run_case(torch_controller, scenario, seed), run_case(onnx_controller, scenario, seed)
        assert comparable(got) == comparable(want), scenario.name
        decisions += got.metrics.decisions
    assert decisions >= 50  # episodes the policy steers, not only ones where it follows its guide


def test_metadata_holds_the_checkpoints_layout(exported):
    data = read(shipped_policy("mappohr"))
    props = {p.key: p.value for p in onnx.load(exported).metadata_props}
    assert props["format"] == FORMAT and props["observation"] == "71" and props["mode"] == "guided"
    assert read_metadata(props) == data["layout"]  # every key of the layout, with its type
    assert props["checkpoint_digest"] == data["digest"]
    policy = OnnxPolicy(exported)
    assert policy.layout == data["layout"]
    assert [x.name for x in policy.session.get_inputs()] == list(INPUTS)
    assert [x.name for x in policy.session.get_outputs()] == list(OUTPUTS)


SNIPPET = '''
from mappohr import make_env
from mappohr.control.onnx import OnnxController

controller = OnnxController("actor.onnx")  # checks the file's format and layout
env = make_env("airport-test", **controller.settings)  # the environment it was trained in
observations, infos = env.reset(seed=0, options={"case": 0})
controller.reset(env, seed=0)  # the policy must fit the environment; GRU states to zero
while env.agents:
    actions = controller.act(env, observations, infos)
    observations, rewards, terminations, truncations, infos = env.step(actions)
print([agent.arrived for agent in env.world.agents])
'''


@pytest.mark.slow
def test_the_runner_plays_an_episode_without_torch(exported):
    # torch made unimportable before anything of ours loads: the README's snippet, then evaluate
    # through the registry's --controller onnx.
    script = "import sys\nsys.modules['torch'] = None\n" + SNIPPET + textwrap.dedent("""
        from mappohr import load_cases
        from mappohr.evaluate import evaluate
        result = evaluate("onnx", load_cases("airport-test")[:1], checkpoint="actor.onnx")
        print(result.rows[0].success, sys.modules["torch"])
        """)
    done = subprocess.run([sys.executable, "-c", script], cwd=exported.parent, capture_output=True, text=True,
                          timeout=300)
    assert done.returncode == 0, done.stderr
    assert done.stdout.splitlines() == ["[True, True]", "1 None"]


@pytest.mark.slow
def test_a_trained_checkpoint_of_another_variant_exports_and_plays(tmp_path):
    # An untrained mappo actor (grid moves, validity mask only): the Python runner takes its
    # environment from the file; --controller onnx, bound to MAPPOHR's, refuses it in one line.
    checkpoint = train_algo("mappo", load_cases("airport-examples"), tmp_path / "run", steps=0, num_envs=1,
                            progress_bar=False)
    out = export_onnx(tmp_path / "mappo.onnx", checkpoint)
    controller = OnnxController(out)
    assert controller.settings["mode"] == "grid" and controller.layout["algo"] == "mappo"
    torch_controller = LearnedController("mappo", str(checkpoint))
    scenario = load_cases("airport-examples")[0]
    assert comparable(run_case(controller, scenario, 3)) == comparable(run_case(torch_controller, scenario, 3))
    with pytest.raises(ValueError, match="a mappo policy, which runs under other settings than --controller onnx"):
        make_controller("onnx", checkpoint=str(out))
    # PPOHR's actor runs in MAPPOHR's environment: --controller onnx plays it.
    ppohr = train_algo("ppohr", load_cases("airport-examples"), tmp_path / "ppohr", steps=0, num_envs=1,
                       progress_bar=False)
    assert make_controller("onnx", checkpoint=str(export_onnx(tmp_path / "ppohr.onnx", ppohr))).layout["algo"] == "ppohr"


def test_the_export_check_catches_a_graph_that_differs(exported):
    actor = LearnedController("mappohr").actor
    check_export(actor, OnnxPolicy(exported))  # the same weights: passes
    with torch.no_grad():
        actor.head.bias[1] += 1e-3  # a small change of what the actor computes
    with pytest.raises(RuntimeError, match="differs from the actor"):
        check_export(actor, OnnxPolicy(exported))


# --- bad input: one line naming the file, exit 2, no traceback; nothing written ----------------

def _maddpg(tmp_path):
    return str(train_algo("maddpg", load_cases("airport-examples"), tmp_path / "maddpg", steps=0, num_envs=1,
                          progress_bar=False))


def test_export_refuses_bad_input_in_one_line(tmp_path, capsys):
    (tmp_path / "broken.pt").write_bytes(b"not a checkpoint")
    (tmp_path / "taken").write_text("mine")
    out = str(tmp_path / "a.onnx")
    for argv, expected in (
            (["--checkpoint", str(tmp_path / "none.pt"), "--out", out], "none.pt: no such checkpoint"),
            (["--checkpoint", str(tmp_path / "broken.pt"), "--out", out], "broken.pt: checkpoint: not a mappohr"),
            (["--checkpoint", _maddpg(tmp_path), "--out", out], "a maddpg checkpoint: only the recurrent actors of"),
            (["--algo", "maddpg", "--out", out], "--algo: maddpg: only the recurrent actors"),
            (["--algo", "mappoh", "--out", out], "--checkpoint: no shipped policy for mappoh"),
            (["--checkpoint", str(shipped_policy("mappohr")), "--algo", "ppohr", "--out", out],
             "a mappohr checkpoint, not ppohr"),
            (["--out", str(tmp_path / "actor.pt")], "expected a file name ending in .onnx"),
            (["--out", str(tmp_path)], "is a folder"),
            (["--out", str(tmp_path / "taken" / "a.onnx")], "is a file, not a folder")):
        assert main(["export", *argv]) == 2, argv
        err = capsys.readouterr().err
        assert err.count("\n") == 1 and expected in err and "Traceback" not in err, (argv, err)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["broken.pt", "maddpg", "taken"]


def test_a_file_that_cannot_be_written_is_one_line_and_leaves_nothing(tmp_path, monkeypatch, capsys):
    def full(source, target):
        raise OSError(errno.ENOSPC, "No space left on device")

    (tmp_path / "actor.onnx").write_text("the old file")
    monkeypatch.setattr("mappohr.files.os.replace", full)
    assert main(["export", "--out", str(tmp_path / "actor.onnx")]) == 2
    err = capsys.readouterr().err
    assert err == f"--out: {tmp_path / 'actor.onnx'}: cannot write it: No space left on device\n"
    assert [p.name for p in tmp_path.iterdir()] == ["actor.onnx"]  # no temporary file left
    assert (tmp_path / "actor.onnx").read_text() == "the old file"


def test_the_onnx_runner_refuses_bad_files_in_one_line(exported, tmp_path, capsys):
    model = onnx.load(exported)
    del model.metadata_props[:]
    onnx.save(model, tmp_path / "bare.onnx")
    model = onnx.load(exported)
    next(p for p in model.metadata_props if p.key == "lookahead").value = "10"
    onnx.save(model, tmp_path / "other.onnx")
    (tmp_path / "junk.onnx").write_bytes(b"\x00junk" * 10)
    for path, expected in ((tmp_path / "none.onnx", "no such ONNX file"), (tmp_path, "a folder, not an ONNX file"),
                           (tmp_path / "junk.onnx", "onnx: not an ONNX model, or a damaged one (Protobuf parsing"),
                           (tmp_path / "bare.onnx", "not an actor written by mappohr export"),
                           (tmp_path / "other.onnx", "does not fit the environment (lookahead: checkpoint 10, "
                                                     "environment 20)")):
        if path.name != "other.onnx":  # that one is refused by the environment it is played in
            with pytest.raises(InputError, match=re.escape(expected)):
                OnnxPolicy(path)
        status = main(["evaluate", "--controller", "onnx", "--checkpoint", str(path), "--cases", "airport-examples",
                       "--out", str(tmp_path / "out")])
        err = capsys.readouterr().err
        assert status == 2 and err.count("\n") == 1 and expected in err and str(path) in err, err
    assert main(["evaluate", "--controller", "onnx", "--cases", "airport-examples", "--out", str(tmp_path / "out")]) == 2
    assert "needs --checkpoint FILE.onnx" in capsys.readouterr().err


@pytest.mark.parametrize("missing", ["onnx", "onnxruntime"])
def test_without_the_export_extra_both_commands_say_how_to_install_it(missing, exported, tmp_path, monkeypatch,
                                                                      capsys):
    monkeypatch.setitem(sys.modules, missing, None)  # import fails as if it were not installed
    commands = [["export", "--out", str(tmp_path / "a.onnx")]]
    if missing == "onnxruntime":
        commands.append(["evaluate", "--controller", "onnx", "--checkpoint", str(exported), "--cases",
                         "airport-examples", "--out", str(tmp_path / "out")])
    for argv in commands:
        assert main(argv) == 2
        err = capsys.readouterr().err
        assert err.count("\n") == 1 and f"needs {'onnx and onnxruntime' if missing == 'onnx' else 'onnxruntime'}" \
            in err and 'pip install "mappohr[export]"' in err, err
