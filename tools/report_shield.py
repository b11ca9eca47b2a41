"""The learned controller under the shield (``mappo-n``) against PIBT, on cases it never saw.

    python tools/report_shield.py --out runs/report-shield [--counts 8 16] [--cases 10] [--seed 0] [--workers 2]
        [--ship]

One protocol, each step a ``mappohr`` command run here (what a user would type), each reused
when its output exists, so that a long run can be resumed:

1. **Demonstrations** (``OUT/demos.npz``): ``pibt-pp`` plays the built-in ``-train`` suites of 8,
   16, 24 and 32 aircraft on LAX, ATL and DFW (120 cases, never a test suite) in ``mappo-n``'s
   environment, seeds from ``--seed``.
2. **Behaviour cloning** (``OUT/clone``): 10 epochs, seed ``--seed``; a fifth of the episodes
   held out, their accuracy printed.
3. **Held-out cases** (``OUT/held/<map>-<count>``): ``mappohr cases generate --dense`` on LAX,
   ATL and DFW for each of ``--counts``, ``--cases`` each, with seeds 880000 + 100 x count + map
   index (seeds used nowhere else: nothing was tuned on them).
4. **Benchmark** (``OUT/benchmark``): ``pibt`` (the shield's own preferences: what the policy
   must beat), ``pibt-pp`` (the best online heuristic), and the clone played greedily alone
   (``mappo-n``), with its first choice under the shield (``mappo-n-first``) and with its whole
   ranking under the shield (``mappo-n-shield``); every success checked by the exact-geometry
   validator. Its ``record.json`` (command, commit, date, machine) and ``benchmark.json`` (the
   cases by digest, the policy by digest) are the record of the published table.

With ``--ship`` the clone becomes the package's ``mappo-n`` policy
(``src/mappohr/data/policies/mappo-n.pt``: the actor, its layout, settings and digest), which
``mappo-n-first`` and ``mappo-n-shield`` play without ``--checkpoint``.

No PPO fine-tuning here. Measured once on validation cases (10 of 8 and 10 of 16 aircraft on
LAX, generated with other seeds), 61,440 ticks of ``mappohr train --shield --init`` (about 13
minutes on two cores) from a clone of a third of these demonstrations moved ``mappo-n-first``
from a mean Total of 312.5 to 405.6 at 8 aircraft and from 7 to 8 solved of 10 at 16: no clear
gain. Nor did one round of the learner's own states (DAgger), measured once on validation
cases (10 each of 8 on LAX and of 16 on LAX and ATL, seeds 777002-777004): ``mappohr
demonstrations --from mappo-n-first --every 100 --solved-only`` on the 8-, 16- and 24-aircraft
``-train`` suites (90 cases and 347 states the shipped clone reached; 713,176 rows; held-out
accuracy 0.966) solved 27 of the 30 under ``-first`` as the shipped clone does, and 26 under the
shield against its 29; cloned together with these demonstrations (``mappohr clone
--demonstrations A B``, DAgger's aggregate; accuracy 0.958), 24 and 22. ``pibt-pp``'s actions
come from its plan of everybody, which a policy that sees four neighbours can only partly
infer; more varied states made that harder, not easier. The protocol measures what imitation
alone gives.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from mappohr.cli import main
from mappohr.learn.checkpoint import export_policy
from mappohr.learn.registry import shipped_policy

MAPS = ("lax", "atl", "dfw")
TRAIN = [f"{m}-{n}-train" for m in MAPS for n in (8, 16, 24, 32)]
CONTROLLERS = ("pibt", "pibt-pp", "mappo-n", "mappo-n-first", "mappo-n-shield")


def run(argv: list[str]) -> None:
    """One mappohr command; a failure stops the protocol."""
    print("$ mappohr " + " ".join(argv), flush=True)
    if main(argv) != 0:
        raise SystemExit(f"mappohr {argv[0]} failed")


def protocol(out: Path, counts: list[int], cases: int, seed: int, workers: int, ship: bool = False) -> Path:
    """Steps 1 to 4 (and the clone shipped); returns the benchmark's folder."""
    demos, clone = out / "demos.npz", out / "clone"
    if not demos.exists():
        run(["demonstrations", "--cases", *TRAIN, "--learner", "mappo-n", "--seed", str(seed), "--out", str(demos)])
    checkpoints = sorted(clone.glob("checkpoint-*.pt"))
    if not checkpoints:
        run(["clone", "--demonstrations", str(demos), "--epochs", "10", "--seed", str(seed), "--out", str(clone)])
        checkpoints = sorted(clone.glob("checkpoint-*.pt"))
    if ship:
        print(f"shipped: {export_policy(checkpoints[-1], shipped_policy('mappo-n'))}")
    held = []
    for count in counts:
        for k, name in enumerate(MAPS):
            folder = out / "held" / f"{name}-{count}"
            if not folder.exists():
                run(["cases", "generate", "--map", name, "--agents", str(count), "--count", str(cases), "--dense",
                     "--seed", str(880000 + 100 * count + k), "--out", str(folder)])
            held.append(str(folder))
    policy = [f"{name}={checkpoints[-1]}" for name in CONTROLLERS if name.startswith("mappo-n")]
    run(["benchmark", "--controllers", ",".join(CONTROLLERS), *[a for p in policy for a in ("--checkpoint", p)],
         "--cases", *held, "--seeds", "1", "--workers", str(workers), "--validate", "--out", str(out / "benchmark")])
    return out / "benchmark"


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--out", required=True, type=Path)
    parser.add_argument("--counts", type=int, nargs="+", default=[8, 16])
    parser.add_argument("--cases", type=int, default=10, help="held-out cases per map and count")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--ship", action="store_true", help="make the clone the package's mappo-n policy")
    args = parser.parse_args()
    print(f"wrote {protocol(args.out, args.counts, args.cases, args.seed, args.workers, args.ship)}")
