"""What every training run writes while it runs: log.csv, TensorBoard scalars, a progress bar;
and Ctrl-C handling that lets the run save before it leaves. Shared by MAPPO and MADDPG."""

from __future__ import annotations

import contextlib
import csv
import math
import signal
from pathlib import Path

import numpy as np
from tqdm import tqdm

LOG_COLUMNS = ("ticks", "decisions", "episodes", "return", "success", "total", "step", "collision", "arrival",
               "all_wait", "all_replan", "replan_against_move", "policy_loss", "value_loss", "entropy", "ticks_per_s")
COMPONENTS = ("step", "collision", "arrival", "all_wait", "all_replan", "replan_against_move")


def log_row(counters: dict, episodes: list[dict], stats: dict, rate: float) -> dict:
    """One row of log.csv: means over the episodes finished since the last row."""
    mean = lambda values: float(np.mean(values)) if episodes else math.nan
    row = {"ticks": counters["ticks"], "decisions": counters["decisions"], "episodes": counters["episodes"],
           "return": mean([e["return"] for e in episodes]), "success": mean([e["success"] for e in episodes]),
           "total": mean([e["total"] for e in episodes]), "ticks_per_s": rate}
    for key in COMPONENTS:
        row[key] = mean([e["components"].get(key, 0.0) for e in episodes])
    for key in ("policy_loss", "value_loss", "entropy"):
        row[key] = stats.get(key, math.nan)
    return row


class RunLog:
    """log.csv (appended on a resume), TensorBoard scalars and the progress bar of one run."""

    def __init__(self, out: Path, steps: int, ticks: int, name: str, resume: bool, progress_bar: bool):
        self.path = out / "log.csv"
        if not (resume and self.path.exists()):
            with open(self.path, "w", newline="") as handle:
                csv.writer(handle).writerow(LOG_COLUMNS)
        from torch.utils.tensorboard import SummaryWriter  # tensorboard: imported only when training
        self.writer = SummaryWriter(str(out / "tensorboard"))
        self.steps = steps
        self.bar = tqdm(total=steps, initial=min(ticks, steps), unit="tick", disable=not progress_bar, desc=name,
                        dynamic_ncols=True)

    def write(self, row: dict) -> None:
        """Append a row, send its scalars, move the bar."""
        with open(self.path, "a", newline="") as handle:
            csv.writer(handle).writerow([row[c] for c in LOG_COLUMNS])
        for key in LOG_COLUMNS[3:]:
            self.writer.add_scalar(key, row[key], row["ticks"])
        self.bar.update(min(row["ticks"], self.steps) - self.bar.n)
        self.bar.set_postfix(decisions=row["decisions"], episodes=row["episodes"], ret=f"{row['return']:.1f}",
                             success=f"{row['success']:.2f}", tps=f"{row['ticks_per_s']:.0f}")

    def close(self) -> None:
        """Flush and close."""
        self.bar.close()
        self.writer.close()

    def __enter__(self) -> "RunLog":
        return self

    def __exit__(self, *exc) -> None:
        self.close()


@contextlib.contextmanager
def interruptible():
    """Within the block, Ctrl-C only sets ``flag["stop"]``: the loop finishes its step and saves."""
    flag = {"stop": False}
    previous = signal.getsignal(signal.SIGINT)
    signal.signal(signal.SIGINT, lambda signum, frame: flag.update(stop=True))
    try:
        yield flag
    finally:
        signal.signal(signal.SIGINT, previous)
