"""The shield's tick with the policy on torch and on onnxruntime, beside ``pibt``'s own.

    PYTHONPATH=src python benchmarks/bench_shield.py [--checkpoint POLICY.pt] [--cases lax-32-train] [--count 3]

Each case is played, in this process and with the same seed, by ``pibt`` (the shield without a
policy: the reference), by ``mappo-n-shield`` with the checkpoint played by torch, and by the
same with its export (``mappohr export``) played by onnxruntime. Per controller: ticks, the
tick's median, 99th percentile, mean and largest time (everything ``act`` does for all agents
at once: the policy, PIBT's step and its plannings), and the policy's own share (its ``step``
for the batch of moving agents). The policy is ``mappo-n``'s shipped one unless ``--checkpoint``.

Figures of 2026-12-24 at ab1ba76 (2 cores, nothing else running; the clone of
tools/report_shield.py, seed 0, since shipped; ``--count 3``, 32 aircraft), times in ms::

    controller     solved  ticks |  tick: p50    p99   mean     max | policy: p50   p99  mean  max
    pibt                0   3002 |       0.85  10.56  16.45  3019.8 |           -
    shield, torch       0   3002 |       1.14  11.58  15.46  3024.6 |         0.23  0.86  0.28  2.1
    shield, onnx        0   3002 |       0.97  10.64  14.97  3011.1 |         0.10  0.26  0.11  0.4

The policy on onnxruntime takes 2.6 x less time than on torch (means), a tenth of the tick's
median; the tick's 99th percentile (10.6 ms) is PIBT's, and its largest ticks are the joint
plannings of head-on meetings (up to their 3 s limit). No controller solved these three cases
within their tick limits. With another process on the second core, torch's step had a 99th
percentile of 42 ms (its thread pool), onnxruntime's (one thread) stayed at 0.25 ms.
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

import numpy as np

from mappohr import load_cases
from mappohr.control.export import export_onnx
from mappohr.control.registry import make_controller
from mappohr.evaluate import run_case
from mappohr.learn.registry import shipped_policy


def timed_policy(controller, seconds: list[float]) -> None:
    """Wrap the shield's policy step: each call's seconds appended to ``seconds``."""
    step = controller.policy.step

    def step_timed(*arrays):
        started = time.perf_counter()
        result = step(*arrays)
        seconds.append(time.perf_counter() - started)
        return result

    controller.policy.step = step_timed


def ms(values) -> str:
    a = np.asarray(values) * 1000.0
    return f"{np.median(a):7.2f} {np.percentile(a, 99):8.2f} {a.mean():7.2f} {a.max():8.1f}" if len(a) else "-"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--checkpoint", default=str(shipped_policy("mappo-n")),
                        help="a mappo-n checkpoint (default: the shipped policy)")
    parser.add_argument("--cases", default="lax-32-train")
    parser.add_argument("--count", type=int, default=3, help="cases of the suite to play")
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    cases = load_cases(args.cases)[:args.count]
    with tempfile.TemporaryDirectory() as scratch:
        exported = str(export_onnx(Path(scratch) / "actor.onnx", args.checkpoint))
        players = {"pibt": ("pibt", None), "shield, torch": ("mappo-n-shield", args.checkpoint),
                   "shield, onnx": ("mappo-n-shield", exported)}
        print(f"{args.cases}, {len(cases)} cases of {len(cases[0].agents)} agents; checkpoint {args.checkpoint}; "
              "times in ms: p50 p99 mean max")
        print(f"{'controller':<14} {'solved':>6} {'ticks':>6} | {'tick':^33} | {'policy step':^33}")
        policy_means = {}
        for label, (name, path) in players.items():
            ticks, policy, solved = [], [], 0
            for k, scenario in enumerate(cases):
                controller = make_controller(name, checkpoint=path)
                if path is not None:
                    timed_policy(controller, policy)
                episode = run_case(controller, scenario, args.seed + k)
                ticks += episode.tick_seconds
                solved += bool(episode.metrics.row()["success"])
            print(f"{label:<14} {solved:>6} {len(ticks):>6} | {ms(ticks)} | {ms(policy)}")
            if policy:
                policy_means[label] = float(np.mean(policy))
        print(f"policy step, torch / onnx: {policy_means['shield, torch'] / policy_means['shield, onnx']:.2f}x")


if __name__ == "__main__":
    main()
