"""Speed at scale: mappohr against POGEMA 1.4 on the same work, in one invocation.

    python benchmarks/bench_scale.py [--pogema-python PATH] [--before-src PATH] [--rounds 5]

Four figures, each measured in a fresh subprocess per run, the runs alternated (mappohr,
[mappohr before], POGEMA, mappohr, ...) over ``--rounds`` rounds; medians are printed, and the
ratio of the medians:

- **crowd**: 64 one-cell agents on a random 64 x 64 map with 30 % obstacles, random actions,
  joint steps per second. mappohr: grid mode, 4-connected (5 actions, as POGEMA), the point
  footprint at d = 0, no rule mask, no cap, tick limit 256; POGEMA: ``GridConfig(num_agents=64,
  size=64, density=0.3, max_episode_steps=256)``, its default observation radius 5.
- **crowd-guided**, **crowd-grid-n**: the crowd's agents and maps in the environments the any-N
  learners train in, against the same POGEMA figure: ``mappohr-n``'s (guided, the rule mask,
  the decision cap, K = 4 with the features for many; random masked actions without Replan, as
  in the aircraft workload) and ``mappo-n``'s (grid mode with each move's worth on the
  cost-to-go; random actions over its mask).
- **aircraft**: 2 aircraft on the airport map (``airport-train``, MAPPOHR's settings without the
  cap, random masked actions without Replan, as in bench_env.py) against POGEMA's 2 agents on
  its 64 x 64 map.
- **dstar**: the ``dstar`` controller with 64 point agents (d = 0, 8-connected, guided) on
  random 64 x 64 maps with 30 % obstacles: milliseconds per tick over whole episodes, its D*
  Lite Replans included, and of the controller's ``act`` alone.
- **validate**: ``mappohr validate`` of a 32-aircraft trajectory over 1,000 ticks on
  ../shared/data/airports/lax_342x222.map (made once per invocation: starts and goals placed
  apart greedily, with room for many collisions; every agent follows its guide path, moving on a tick with probability 0.1, so that the episode lasts).

What "same work" means here: one joint step for every agent, random actions drawn uniformly
by the driver (POGEMA: over its 5 actions; mappohr crowd: over its 5, an invalid one becomes
Wait), the episode reset when it ends, the same number of steps. Each step returns every
agent's local observation, its reward and the episode flags. POGEMA's observation is three
11 x 11 layers (obstacles, agents, target); mappohr's is its feature vector (nearest agent,
20-cell look-ahead, up/down probes) plus the action mask, the safety-distance collision test
and the trajectory record, so mappohr does somewhat more per step, not less. Moves into
occupied cells differ in kind (POGEMA refuses them; mappohr lets them collide and freezes the
colliders), and both count a step the same.

``--before-src`` runs the mappohr figures a second time with another source tree on
``PYTHONPATH`` (the code before this change: ``git archive 3ce9d09 src | tar -x -C DIR``, then
``--before-src DIR/src``), alternated with the others: the "before" and "after" figures below
come from one invocation. The validator's reports are compared too (they must be identical).

Figures of 2026-12-24 (2 cores, nothing else running; medians of 5 rounds, one invocation at
6acaaf9: ``python benchmarks/bench_scale.py --pogema-python POGEMA_VENV/bin/python --before-src
BEFORE/src --only crowd crowd-guided crowd-grid-n aircraft``; "before" is commit e209862, the
observation's per-neighbour tests not yet inlined)::

    workload      before               after                POGEMA     goal
    crowd         4,346 steps/s (1.54x) 5,084 (1.81x)        2,814      >= 1x POGEMA: met
    crowd-guided  2,710 (0.97x)        3,370 (1.21x)        2,795      >= 1x POGEMA: met
    crowd-grid-n  3,113 (1.13x)        3,929 (1.43x)        2,751      >= 1x POGEMA: met
    aircraft      26,251 (2.46x)       27,991 (2.62x)       10,685     >= 4x POGEMA: not met

The figures of 2026-12-15 (dstar 3.5 ms per tick, act 0.12 ms; validate 0.4 s for 2,138
problems) were not measured again. The ratios move by about 0.3 from run to run on this machine.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import time
from pathlib import Path

HERE = Path(__file__).resolve()
SRC = HERE.parents[1] / "src"
LAX = HERE.parents[2] / "shared" / "data" / "airports" / "lax_342x222.map"


# The any-N learners' workloads: the crowd's agents and maps in each learner's own environment.
LEARNER_WORKLOADS = {"crowd-guided": "mappohr-n", "crowd-grid-n": "mappo-n"}


# --- workers: each runs in its own subprocess and prints one JSON line --------------------


def crowd_cases(agents: int, size: int, density: float, count: int, seed: int):
    """``count`` random maps (the free cells' largest 4-connected component) with random starts and goals."""
    import numpy as np
    from scipy import ndimage

    from mappohr import Footprint, GridMap
    from mappohr.scenario import AgentSpec, Scenario

    rng = np.random.default_rng(seed)
    cases = []
    while len(cases) < count:
        blocked = rng.random((size, size)) < density
        labels, _ = ndimage.label(~blocked)
        ys, xs = np.nonzero(labels == np.argmax(np.bincount(labels.ravel())[1:]) + 1)
        if len(xs) < 2 * agents:
            continue
        picks = rng.choice(len(xs), 2 * agents, replace=False).reshape(-1, 2)
        specs = tuple(AgentSpec((int(xs[a]), int(ys[a])), (int(xs[b]), int(ys[b]))) for a, b in picks)
        cases.append(Scenario(f"random-{len(cases)}", GridMap(blocked), specs, Footprint.preset("point"), 0.0, 4))
    return cases


def timed_steps(env, steps: int, draw) -> float:
    """Joint steps per second of ``steps`` steps, random actions from ``draw``, resets included."""
    observations, _ = env.reset(seed=0)
    began = time.perf_counter()
    for _ in range(steps):
        if not env.agents:
            observations, _ = env.reset()
        observations, *_ = env.step(draw(observations))
    return steps / (time.perf_counter() - began)


def work_crowd(args) -> dict:
    """mappohr, crowd: grid mode, uniform random actions."""
    import numpy as np

    from mappohr import make_env

    env = make_env(crowd_cases(args.agents, 64, 0.3, 3, args.seed), mode="grid", rule_mask=False,
                   decision_cap=None, tick_limit=256)
    rng = np.random.default_rng(args.seed)
    draw = lambda _: dict(zip(env.agents, rng.integers(env.n_actions, size=len(env.agents)).tolist()))
    timed_steps(env, 100, draw)  # warm up: compiled code, guide paths, cost-to-go fields
    return {"steps_per_s": timed_steps(env, args.steps, draw)}


def work_learner(args) -> dict:
    """mappohr, 64 point agents in an any-N learner's own environment, random masked actions."""
    import numpy as np

    from mappohr import make_env
    from mappohr.env import REPLAN
    from mappohr.learn.config import env_settings

    settings = {**env_settings(args.algo), "tick_limit": 256}
    env = make_env(crowd_cases(args.agents, 64, 0.3, 3, args.seed), **settings)
    rng = np.random.default_rng(args.seed)
    guided = settings["mode"] == "guided"

    def draw(observations):
        # Uniform over the allowed actions (guided: Replan taken out, as in the aircraft workload).
        masks = np.stack([observations[a]["action_mask"] for a in env.agents])
        masks = masks[:, :REPLAN] if guided else masks
        return dict(zip(env.agents, np.argmax(masks * rng.random(masks.shape), axis=1).tolist()))

    timed_steps(env, 100, draw)
    return {"steps_per_s": timed_steps(env, args.steps, draw)}


def work_aircraft(args) -> dict:
    """mappohr, 2 aircraft: random masked actions without Replan."""
    import numpy as np

    from mappohr import load_cases, make_env
    from mappohr.env import REPLAN

    env = make_env(load_cases("airport-train"), decision_cap=None)
    rng = np.random.default_rng(args.seed)

    def draw(observations):
        # Uniform over the allowed of Move, Wait, Back (Wait is always allowed), vectorized as POGEMA's draw is.
        masks = np.stack([observations[a]["action_mask"][:REPLAN] for a in env.agents])
        return dict(zip(env.agents, np.argmax(masks * rng.random(masks.shape), axis=1).tolist()))

    timed_steps(env, 200, draw)
    return {"steps_per_s": timed_steps(env, args.steps, draw)}


def work_pogema(args) -> dict:
    """POGEMA 1.4: the same agents, size and density, uniform random actions."""
    import numpy as np
    from pogema import GridConfig, pogema_v0

    env = pogema_v0(grid_config=GridConfig(num_agents=args.agents, size=64, density=0.3, seed=args.seed,
                                           max_episode_steps=256))
    rng = np.random.default_rng(args.seed)

    def run(steps):
        env.reset()
        began = time.perf_counter()
        for _ in range(steps):
            _, _, terminated, truncated, _ = env.step(rng.integers(5, size=args.agents).tolist())
            if all(terminated) or all(truncated):
                env.reset()
        return steps / (time.perf_counter() - began)

    run(100)
    return {"steps_per_s": run(args.steps)}


def work_dstar(args) -> dict:
    """The dstar controller's milliseconds per tick at 64 point agents, over whole episodes."""
    from mappohr import make_env
    from mappohr.control import make_controller

    controller = make_controller("dstar")
    cases = crowd_cases(64, 64, 0.3, args.episodes, args.seed)
    cases = [type(c)(c.name, c.map, c.agents, c.footprint, c.safety_distance, 8) for c in cases]
    env = make_env(cases, **controller.settings)
    ticks, total, acting = 0, 0.0, 0.0
    for case in range(-1, len(cases)):  # case -1: a warm-up episode on case 0, not counted
        observations, infos = env.reset(seed=0, options={"case": max(case, 0)})
        controller.reset(env, 0)
        began = time.perf_counter()
        while env.agents:
            t0 = time.perf_counter()
            actions = controller.act(env, observations, infos)
            t1 = time.perf_counter()
            observations, _, _, _, infos = env.step(actions)
            if case >= 0:
                acting += t1 - t0
                ticks += 1
        if case >= 0:
            total += time.perf_counter() - began
    return {"ms_per_tick": 1e3 * total / ticks, "act_ms_per_tick": 1e3 * acting / ticks, "ticks": ticks}


def work_validate(args) -> dict:
    """The validator's seconds on the trajectories file, and a digest of its reports."""
    import hashlib

    from mappohr.validate import validate_file

    began = time.perf_counter()
    reports = validate_file(args.trajectories)
    seconds = time.perf_counter() - began
    text = json.dumps([(r.name, r.claimed_success, r.problems) for r in reports])
    return {"seconds": seconds, "problems": sum(len(r.problems) for r in reports),
            "digest": hashlib.sha1(text.encode()).hexdigest()[:12]}


WORKERS = {"crowd": work_crowd, "learner": work_learner, "aircraft": work_aircraft, "pogema": work_pogema, "dstar": work_dstar,
           "validate": work_validate}


# --- the trajectories file of the validation figure ----------------------------------------


def make_trajectories(path: Path, map_path: Path, agents: int, ticks: int, seed: int) -> dict:
    """A trajectories file of ``agents`` aircraft over (up to) ``ticks`` ticks on ``map_path``."""
    import numpy as np

    from mappohr import Footprint, load_map, make_env
    from mappohr.env import MOVE, WAIT
    from mappohr.evaluate import trajectory
    from mappohr.metrics import case_metrics
    from mappohr.scenario import AgentSpec, Scenario

    grid = load_map(map_path)
    probe = Scenario("probe", grid, (AgentSpec((0, 0), (0, 0)),), Footprint.preset("aircraft"), 1.0, 8)
    model = probe.collision
    reach, clash = model.reach, model.offset_table.any(axis=(0, 1))  # a collision at some pair of headings
    rng = np.random.default_rng(seed)
    free = np.argwhere(~model.cspace.any(axis=0))
    chosen: list[tuple[int, int]] = []
    for y, x in free[rng.permutation(len(free))]:
        if all(not (abs(cx - x) <= reach and abs(cy - y) <= reach and clash[cy - y + reach, cx - x + reach])
               for cx, cy in chosen):
            chosen.append((int(x), int(y)))
        if len(chosen) == 2 * agents:
            break
    specs = tuple(AgentSpec(chosen[2 * i], chosen[2 * i + 1]) for i in range(agents))
    scenario = Scenario("lax-32", grid, specs, probe.footprint, 1.0, 8)
    env = make_env([scenario], mode="guided", rule_mask=False, decision_cap=None, tick_limit=ticks)
    observations, _ = env.reset(seed=seed)
    while env.agents:  # follow the guide, slowly
        moves = rng.random(len(env.agents)) < 0.1
        observations, *_ = env.step({a: MOVE if m else WAIT for a, m in zip(env.agents, moves)})
    world = env.world
    record = trajectory(world, case_metrics(world, "slow-follow"))
    path.write_text(json.dumps({"controller": "slow-follow", "cases": [record]}))
    return {"agents": agents, "ticks": world.tick, "collided": int(world.collided.sum()),
            "arrived": int(world.arrived.sum())}


# --- the driver ----------------------------------------------------------------------------


def run_worker(python: str, src: Path | None, kind: str, args, extra: list[str]) -> dict:
    """One measurement in a fresh subprocess of ``python`` with ``src`` on PYTHONPATH."""
    env = dict(os.environ)
    if src is not None:
        env["PYTHONPATH"] = str(src)
    command = [python, str(HERE), "--worker", kind, "--seed", str(args.seed), *extra]
    done = subprocess.run(command, env=env, capture_output=True, text=True, check=False)
    if done.returncode:
        raise RuntimeError(f"{kind} worker failed:\n{done.stderr[-2000:]}")
    return json.loads(done.stdout.strip().splitlines()[-1])


def pogema_available(python: str) -> bool:
    """Whether ``python`` can import pogema."""
    done = subprocess.run([python, "-c", "import pogema"], capture_output=True, check=False)
    return done.returncode == 0


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("Figures")[0],
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--pogema-python", default=sys.executable,
                        help="an interpreter that imports pogema 1.4 (default: this one; skipped if it cannot)")
    parser.add_argument("--before-src", type=Path, help="a second mappohr source tree to measure alternately")
    parser.add_argument("--rounds", type=int, default=5)
    parser.add_argument("--map", type=Path, default=LAX, help="the validation figure's map (default: %(default)s)")
    parser.add_argument("--seed", type=int, default=0)
    workloads = ("crowd", *LEARNER_WORKLOADS, "aircraft", "dstar", "validate")
    parser.add_argument("--only", nargs="*", choices=workloads, default=list(workloads))
    parser.add_argument("--crowd-steps", type=int, default=1500)
    parser.add_argument("--aircraft-steps", type=int, default=8000)
    parser.add_argument("--dstar-episodes", type=int, default=2)
    parser.add_argument("--worker", choices=sorted(WORKERS), help=argparse.SUPPRESS)
    parser.add_argument("--agents", type=int, default=64, help=argparse.SUPPRESS)
    parser.add_argument("--steps", type=int, default=1000, help=argparse.SUPPRESS)
    parser.add_argument("--episodes", type=int, default=2, help=argparse.SUPPRESS)
    parser.add_argument("--trajectories", help=argparse.SUPPRESS)
    parser.add_argument("--algo", help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.worker:
        print(json.dumps(WORKERS[args.worker](args)))
        return
    measure(args)


def measure(args) -> None:
    """Alternate the runs over the rounds and print medians and ratios."""
    pogema = pogema_available(args.pogema_python)
    if not pogema:
        print(f"POGEMA is not importable by {args.pogema_python}: the reference is skipped "
              "(give --pogema-python PATH)")
    sides = [("mappohr", sys.executable, SRC)] + \
        ([("before", sys.executable, args.before_src.resolve())] if args.before_src else [])
    jobs = []  # (workload, side, python, src, worker, extra)
    if "crowd" in args.only:
        jobs += [("crowd", s, py, src, "crowd", ["--steps", str(args.crowd_steps)]) for s, py, src in sides]
        if pogema:
            jobs.append(("crowd", "pogema", args.pogema_python, None, "pogema", ["--steps", str(args.crowd_steps)]))
    for workload, algo in LEARNER_WORKLOADS.items():
        if workload in args.only:
            jobs += [(workload, s, py, src, "learner", ["--steps", str(args.crowd_steps), "--algo", algo])
                     for s, py, src in sides]
            if pogema:
                jobs.append((workload, "pogema", args.pogema_python, None, "pogema", ["--steps", str(args.crowd_steps)]))
    if "aircraft" in args.only:
        jobs += [("aircraft", s, py, src, "aircraft", ["--steps", str(args.aircraft_steps)]) for s, py, src in sides]
        if pogema:
            jobs.append(("aircraft", "pogema", args.pogema_python, None, "pogema",
                         ["--agents", "2", "--steps", str(args.aircraft_steps)]))
    if "dstar" in args.only:
        jobs += [("dstar", s, py, src, "dstar", ["--episodes", str(args.dstar_episodes)]) for s, py, src in sides]
    if "validate" in args.only:
        path = Path(os.environ.get("TMPDIR", "/tmp")) / "mappohr-bench-scale-trajectories.json"
        made = make_trajectories(path, args.map, 32, 1000, args.seed)
        print(f"validation file: {made['agents']} aircraft, {made['ticks']} ticks, {made['arrived']} arrived, "
              f"{made['collided']} collided")
        jobs += [("validate", s, py, src, "validate", ["--trajectories", str(path)]) for s, py, src in sides]
    results: dict[tuple[str, str], list[dict]] = {}
    for round_ in range(args.rounds):
        for workload, side, python, src, worker, extra in jobs:
            results.setdefault((workload, side), []).append(run_worker(python, src, worker, args, extra))
        print(f"round {round_ + 1} of {args.rounds} done", file=sys.stderr)
    report(results)


def median(runs: list[dict], key: str) -> float:
    """The median of one figure over the rounds."""
    return statistics.median(r[key] for r in runs)


def report(results: dict) -> None:
    """Print each workload's medians and the ratios against the reference sides."""
    for workload, key, unit, better in (("crowd", "steps_per_s", "joint steps/s", "higher"),
                                        *((w, "steps_per_s", "joint steps/s", "higher") for w in LEARNER_WORKLOADS),
                                        ("aircraft", "steps_per_s", "joint steps/s", "higher"),
                                        ("dstar", "ms_per_tick", "ms per tick", "lower"),
                                        ("validate", "seconds", "s", "lower")):
        sides = {side: runs for (w, side), runs in results.items() if w == workload}
        if not sides:
            continue
        print(f"{workload}: {unit} ({better} is better), median of {len(next(iter(sides.values())))} runs")
        for side, runs in sides.items():
            line = f"    {side:<8} {median(runs, key):10.1f}"
            if workload == "dstar":
                line += f"   (act alone {median(runs, 'act_ms_per_tick'):.2f} ms, {runs[0]['ticks']} ticks)"
            if workload == "validate":
                line += f"   ({runs[0]['problems']} problems, reports {runs[0]['digest']})"
            print(line)
        mine = median(sides["mappohr"], key)
        for other in ("pogema", "before"):
            if other in sides:
                ratio = mine / median(sides[other], key)
                print(f"    mappohr / {other}: {ratio:.2f}")
        if workload == "validate" and len({runs[0]["digest"] for runs in sides.values()}) > 1:
            print("    THE REPORTS DIFFER between the source trees")


if __name__ == "__main__":
    main()
