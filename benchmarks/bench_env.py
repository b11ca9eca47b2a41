"""Environment joint steps per second on the airport map, random masked actions.

    python benchmarks/bench_env.py [--steps 5000] [--seed 0]

Aircraft, d = 1, MAPPOHR's settings but without the decision cap (so episodes run to their
ends). For 2 and for 8 aircraft: random actions drawn from the action mask with Replan taken
out, then with Replan allowed. Each episode is reset on the next case when it ends; a joint
step is one ``env.step`` for all agents, observations, masks and rewards included. Printed
beside: the time of a bare ``World.step`` (moves, collisions, rewards, probes) and of the
masks and observations, to show where the time goes.
"""

from __future__ import annotations

import argparse
import random
import time

import numpy as np

from mappohr import load_cases, load_map, make_env
from mappohr.cases import generate_cases
from mappohr.env import REPLAN


def run(env, steps: int, replan: bool, seed: int) -> float:
    rng = random.Random(seed)
    observations, _ = env.reset(seed=seed)
    began = time.perf_counter()
    for _ in range(steps):
        if not env.agents:
            observations, _ = env.reset()
        actions = {}
        for agent in env.agents:
            allowed = [u for u, ok in enumerate(observations[agent]["action_mask"].tolist()) if ok]
            if not replan and len(allowed) > 1 and REPLAN in allowed:
                allowed.remove(REPLAN)
            actions[agent] = rng.choice(allowed)
        observations, *_ = env.step(actions)
    return steps / (time.perf_counter() - began)


def profile(env, steps: int, seed: int) -> dict:
    """Seconds per step spent in the world, the masks and the observations."""
    from mappohr.env.observation import observe
    from mappohr.env.rules import action_masks

    rng = np.random.default_rng(seed)
    env.reset(seed=seed)
    spent = {"world step (moves, collisions, rewards, risk probes)": 0.0, "masks": 0.0, "observations": 0.0}
    for _ in range(steps):
        if env.world.status() != (False, False):
            env.reset()
        world = env.world
        masks = env.masks
        actions = np.array([int(rng.choice(np.flatnonzero(m[:3] if m[:3].any() else m))) for m in masks])
        t0 = time.perf_counter()
        world.step(actions, masks)
        t1 = time.perf_counter()
        env.masks = action_masks(world)
        t2 = time.perf_counter()
        env.vectors = observe(world)
        t3 = time.perf_counter()
        for key, dt in zip(spent, (t1 - t0, t2 - t1, t3 - t2)):
            spent[key] += dt
    return {k: 1e6 * v / steps for k, v in spent.items()}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--steps", type=int, default=5000)
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    suites = {2: load_cases("airport-train"), 8: generate_cases(load_map("airport"), 8, 5, 1.0, seed=args.seed)}
    for agents, cases in suites.items():
        env = make_env(cases, decision_cap=None)
        run(env, 200, True, args.seed)  # warm up: compiled code, guide paths, cost-to-go fields
        without = run(env, args.steps, False, args.seed)
        with_replan = run(env, args.steps, True, args.seed)
        print(f"{agents} aircraft: {without:8.0f} joint steps/s without Replan, {with_replan:8.0f} with Replan")
        for part, us in profile(env, args.steps // 2, args.seed).items():
            print(f"    {part:<55} {us:7.1f} us/step")


if __name__ == "__main__":
    main()
