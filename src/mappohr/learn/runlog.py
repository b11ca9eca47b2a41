"""What every training run writes while it runs: log.csv, TensorBoard scalars, a progress bar;
and Ctrl-C and SIGTERM handling that lets the run save before it leaves. Shared by MAPPO and
MADDPG.

log.csv is rewritten atomically with every row (a few hundred rows: cheap), so a kill at any
moment leaves the old file or the new one, never half a row. On a resume it is first trimmed
to the rows at or before the checkpoint's tick, and TensorBoard is told to drop the scalars
after it (``purge_step``), so that the rows of a run killed after its last checkpoint are not
there twice.
"""

from __future__ import annotations

import contextlib
import csv
import io
import math
import signal
import threading
from pathlib import Path

import numpy as np
from tqdm import tqdm

from ..files import atomic_write_text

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


def kept_rows(path: Path, ticks: int) -> list[list[str]]:
    """The rows of an existing log.csv at or before ``ticks``, in order and with rising ticks;
    a row that does not parse (written by hand, or an older version's half row) is dropped."""
    if not path.exists():
        return []
    rows, last = [], -1
    with open(path, newline="", encoding="utf-8") as handle:
        for row in list(csv.reader(handle))[1:]:
            try:
                at = int(row[0])
            except (IndexError, ValueError):
                continue
            if len(row) == len(LOG_COLUMNS) and last < at <= ticks:
                rows.append(row)
                last = at
    return rows


class RunLog:
    """log.csv (trimmed to ``ticks`` and continued on a resume), TensorBoard scalars and the
    progress bar of one run."""

    def __init__(self, out: Path, steps: int, ticks: int, name: str, resume: bool, progress_bar: bool):
        self.path = out / "log.csv"
        self.rows = kept_rows(self.path, ticks) if resume else []
        self._flush()
        from torch.utils.tensorboard import SummaryWriter  # tensorboard: imported only when training
        # purge_step: TensorBoard hides what an earlier run of this folder logged from this tick on.
        self.writer = SummaryWriter(str(out / "tensorboard"), purge_step=ticks if resume and ticks else None)
        self.steps = steps
        self.bar = tqdm(total=steps, initial=min(ticks, steps), unit="tick", disable=not progress_bar, desc=name,
                        dynamic_ncols=True)

    def _flush(self) -> None:
        text = io.StringIO(newline="")
        writer = csv.writer(text, lineterminator="\n")
        writer.writerow(LOG_COLUMNS)
        writer.writerows(self.rows)
        atomic_write_text(self.path, text.getvalue())

    def write(self, row: dict) -> None:
        """Add a row (the file is rewritten atomically), send its scalars, move the bar."""
        self.rows.append([str(row[c]) for c in LOG_COLUMNS])
        self._flush()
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


class Interrupted(KeyboardInterrupt):
    """A training stopped by Ctrl-C or SIGTERM after saving; ``signal`` says which."""

    def __init__(self, message: str, signum: int = signal.SIGINT):
        super().__init__(message)
        self.signal = signum


STOPPING = (signal.SIGINT, signal.SIGTERM)


@contextlib.contextmanager
def interruptible():
    """Within the block, Ctrl-C and SIGTERM only set ``flag["stop"]`` (and ``flag["signal"]``):
    the loop finishes its step and saves. Outside the main thread, where Python cannot take
    signals, the block runs as it is."""
    flag = {"stop": False, "signal": None}
    if threading.current_thread() is not threading.main_thread():
        yield flag
        return
    previous = {s: signal.getsignal(s) for s in STOPPING}
    for s in STOPPING:
        signal.signal(s, lambda signum, frame: flag.update(stop=True, signal=signum))
    try:
        yield flag
    finally:
        for s, handler in previous.items():
            signal.signal(s, handler)


def stopped(flag: dict, checkpoint: Path, ticks: int) -> Interrupted:
    """The exception a training leaves with after a signal, its checkpoint saved."""
    name = signal.Signals(flag["signal"] or signal.SIGINT).name
    return Interrupted(f"stopped by {name} at tick {ticks}; saved {checkpoint} (continue with --resume)",
                       flag["signal"] or signal.SIGINT)
