"""``mappohr benchmark``: every controller on every case of every suite, for several seeds, as
independent jobs on this machine or a Dask cluster; one row per episode, a summary, figures.

- A job is one (controller, suite, case, seed). Seed ``s`` plays case i of its suite with the
  episode seed ``s + i``, as ``mappohr evaluate --seed s`` does, so a row is that command's row
  of the case; ``--seeds K`` runs s = 0..K-1. The same seeds give the same rows in this process,
  on many workers or on a cluster, but for the measured times (:data:`TIME_COLUMNS`).
- Jobs run longest first, by agents x tick limit (how POGEMA's evaluation toolbox orders its
  jobs): the long ones do not end up alone at the end while the other workers idle.
- ``OUT/results.csv`` holds one row per episode (:data:`RESULT_COLUMNS`: those of ``evaluate``,
  ``n_agents``, ``seed``, ``reason`` and ``solve_s`` among them, then ``suite``, ``map``,
  ``tick_ms_p50``, ``tick_ms_p99``, ``tick_ms_mean``, ``tick_ms_max``, ``validated``),
  rewritten atomically as jobs finish (at most once a second, and at the end, whether the run
  finished, failed or was interrupted). A rerun keeps the rows
  already there and runs only the missing jobs; ``OUT/benchmark.json`` records what the rows
  depend on beside the job (each solver's time limit, each learned controller's policy file,
  each case's content) and a rerun that differs where rows depend on it is refused rather than
  mixing two benchmarks in one table.
- ``tick_ms_p50``/``tick_ms_p99``/``tick_ms_mean``/``tick_ms_max``: the median, 99th
  percentile, mean and largest over the episode's ticks of the controller's thinking time for
  every agent at once: ``act`` and the tick's Replans (which
  the environment runs for a guided controller; the rest of the environment's step, moves,
  observations and masks, is not in it); ``solve_s``: an offline
  solver's seconds before the first tick (empty for an online controller, whose thinking is all
  in its ticks). ``reason``: why the episode ended (:data:`mappohr.evaluate.REASONS`).
- ``--validate`` re-checks every episode with the exact-geometry validator inside its job (so it
  runs in parallel too); ``validated`` says ``confirmed``, ``refuted: <the first problem>`` or
  ``not a success``, and a refuted success counts as a failure in the summary.
- ``OUT/summary.csv`` and ``summary.md``, per controller x suite: the episodes, the success
  rate, the means of Added, Waiting and Total over every episode (a failure costs what
  docs/model.md#metrics says, never less than a success) and over the common set (the episodes,
  case and seed, that every controller of the run solved, leaving out controllers that solved
  none of the suite's: so that ``follow`` or ``random`` does not empty it), the median solve time and the
  medians over the episodes of their tick-time p50 and p99. ``OUT/benchmark.png``: success rate,
  mean Total and tick time against the number of agents, one line per controller.
- ``OUT/record.json``: the run's record (:func:`mappohr.records.run_record`: the command, the
  commit, the date, the machine, the software), the episodes ``ran`` and ``kept``, and the summary
  rows; ``docs/tables.py`` makes published tables from such records.
- A learned controller plays its ``checkpoints`` file, or the policy shipped in the package; the
  file travels with the jobs (workers need no copy of it) and its digest is in benchmark.json.
- Each job runs torch on one thread (as ``compare``'s trainings do): W workers use W cores.
"""

from __future__ import annotations

import atexit
import csv
import hashlib
import json
import math
import shutil
import sys
import tempfile
import time
from contextlib import contextmanager
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Iterable, Mapping, Sequence

import numpy as np
from tqdm import tqdm

from .control.registry import controller_spec, controllers_taking, make_controller
from .errors import InputError
from .evaluate import COLUMNS, Episode, cell_text, csv_text, run_case
from .executors import Execution, run_jobs
from .files import atomic_write_text
from .maps import save_map
from .records import run_record, write_record
from .scenario import Scenario, load_cases, save_scenario

EXTRA_COLUMNS = ("suite", "map", "tick_ms_p50", "tick_ms_p99", "tick_ms_mean", "tick_ms_max", "validated")
RESULT_COLUMNS = COLUMNS + EXTRA_COLUMNS
KEY = ("controller", "suite", "case", "seed")  # one job, one row
# Measured wall time: these differ from run to run, everything else is fixed by the seeds.
# (Total holds Planning, the measured replanning time, for an online controller.)
TIME_COLUMNS = ("planning", "total", "solve_s", "tick_ms_p50", "tick_ms_p99", "tick_ms_mean", "tick_ms_max")
SUMMARY_COLUMNS = ("controller", "suite", "agents", "episodes", "successes", "success_rate", "added", "waiting",
                   "total", "common_episodes", "common_added", "common_waiting", "common_total", "solve_s_median",
                   "tick_ms_p50", "tick_ms_p99", "tick_ms_mean", "tick_ms_max")
CONFIRMED, NOT_A_SUCCESS, REFUTED = "confirmed", "not a success", "refuted"
OPTIONS_FILE, RESULTS_FILE = "benchmark.json", "results.csv"
WRITE_EVERY = 1.0  # seconds between two rewrites of results.csv: a crash loses a second of rows at most
MARKERS = ("o", "s", "^", "D", "v", "P", "X", "*")


@dataclass(frozen=True)
class BenchmarkSettings:
    """What ``mappohr benchmark`` was asked: the controllers, the suites (anything
    :func:`~mappohr.scenario.load_cases` takes: built-in suite names, folders, files), the output
    folder, the number of seeds, the offline solvers' time limit (None: each one's default),
    whether to validate, where the jobs run, the checkpoint of a learned controller by name
    (one that is not named plays its shipped policy), and how many of a MovingAI ``.scen``
    file's tasks make its one case."""

    controllers: tuple[str, ...]
    cases: tuple[str, ...]
    out: Path
    seeds: int = 1
    time_limit: float | None = None
    validate: bool = False
    execution: Execution = field(default_factory=Execution)
    progress: bool = False
    checkpoints: Mapping[str, str] = field(default_factory=dict)
    scen_agents: int | None = None


@dataclass(frozen=True)
class Job:
    """One episode to play: ``controller`` on case ``case`` (``Shared.scenarios[index]``, the
    ``position``-th of suite ``suite``) with evaluation seed ``seed``."""

    controller: str
    suite: str
    case: str
    index: int
    position: int
    seed: int
    agents: int
    tick_limit: int
    time_limit: float | None = None
    validate: bool = False

    @property
    def key(self) -> tuple[str, str, str, str]:
        """The row's key in results.csv, as text (what the file gives back)."""
        return self.controller, self.suite, self.case, str(self.seed)

    @property
    def cost(self) -> int:
        """How long the job may take, by the measure the order uses: agents x tick limit."""
        return self.agents * self.tick_limit


@dataclass(frozen=True)
class Policy:
    """A learned controller's policy file as the jobs carry it: where it was read, its digest,
    its bytes (half a megabyte for the shipped one, sent once to each worker)."""

    path: str
    digest: str
    data: bytes = field(repr=False)

    @classmethod
    def read(cls, path: str | Path) -> "Policy":
        """The file at ``path``."""
        data = Path(path).read_bytes()
        return cls(str(path), hashlib.sha1(data).hexdigest(), data)

    def local_path(self) -> str:
        """The file here: where it was read when that is the same file on this machine, else a
        copy in a temporary folder of this process (a worker on another machine, another install)."""
        here = Path(self.path)
        if here.is_file() and hashlib.sha1(here.read_bytes()).hexdigest() == self.digest:
            return self.path
        if self.digest not in _COPIES:
            folder = tempfile.mkdtemp(prefix="mappohr-policy-")
            atexit.register(shutil.rmtree, folder, True)
            copy = Path(folder) / (here.name or "policy.pt")
            copy.write_bytes(self.data)
            _COPIES[self.digest] = str(copy)
        return _COPIES[self.digest]


_COPIES: dict[str, str] = {}  # a worker's copies of policy files, by digest


@dataclass(frozen=True)
class Shared:
    """What every job reads, sent once to each worker: the scenarios (a job names its own by
    index) and the policy files of the learned controllers, by controller name."""

    scenarios: tuple[Scenario, ...]
    policies: Mapping[str, Policy]


@dataclass
class Benchmark:
    """What a run produced: the rows of the jobs asked (old and new), the summary, the counts."""

    out: Path
    rows: list[dict]
    summary: list[dict]
    ran: int
    kept: int
    files: list[Path]


# --- the jobs ---------------------------------------------------------------------------------

def load_suites(specs: Sequence[str], scen_agents: int | None = None) -> dict[str, list[Scenario]]:
    """The scenarios of each suite spec, in its order; every problem of every spec in one error."""
    suites, problems = {}, []
    for spec in specs:
        if spec in suites:
            problems.append(f"--cases: {spec}: named twice")
            continue
        try:
            suites[spec] = load_cases(spec, scen_agents)
        except InputError as err:
            problems.extend(err.problems)
            continue
        names = [s.name for s in suites[spec]]
        problems += [f"{spec}: two cases named {name!r}: the rows could not tell them apart"
                     for name in sorted({n for n in names if names.count(n) > 1})]
    if problems:
        raise InputError(problems)
    return suites


def tick_limit(scenario: Scenario) -> int:
    """The episode's tick limit (the environment's default, from the guide paths)."""
    from .env.world import case_data

    try:
        return case_data(scenario).tick_limit
    except ValueError as err:  # an agent that cannot reach its goal
        raise InputError.one(scenario.source or scenario.name, "agents", str(err)) from None


def plan_jobs(settings: BenchmarkSettings, suites: Mapping[str, Sequence[Scenario]]) -> list[Job]:
    """Every controller x case x seed, longest first (agents x tick limit); equal ones in the
    order controller, suite, case, seed as given (the sort is stable)."""
    limits = time_limits(settings.controllers, settings.time_limit)
    # (suite, position in it, scenario); a job names its scenario by the index in this list, Shared's order
    cases = [(suite, position, scenario) for suite, scenarios in suites.items()
             for position, scenario in enumerate(scenarios)]
    ticks = [tick_limit(scenario) for _, _, scenario in cases]
    jobs = [Job(controller, suite, scenario.name, i, position, seed, len(scenario.agents), ticks[i],
                limits.get(controller), settings.validate)
            for controller in settings.controllers
            for i, (suite, position, scenario) in enumerate(cases)
            for seed in range(settings.seeds)]
    return sorted(jobs, key=lambda job: -job.cost)


def policies(controllers: Iterable[str], checkpoints: Mapping[str, str]) -> dict[str, Policy]:
    """The policy file of every learned controller: its checkpoint, else the shipped policy."""
    from .learn.registry import shipped_policy

    found = {}
    for name in controllers:
        spec = controller_spec(name)
        if spec.takes_checkpoint:
            path = checkpoints.get(name) or shipped_policy(spec.learner or name)
            found[name] = Policy.read(path)
    return found


def time_limits(controllers: Iterable[str], time_limit: float | None) -> dict[str, float]:
    """The seconds per case of each controller that plans within a limit: ``time_limit``, or its
    registration's default."""
    limits = {}
    for name in controllers:
        spec = controller_spec(name)
        if spec.takes_time_limit:
            limits[name] = float(time_limit if time_limit is not None else spec.time_limit)
    return limits


def run_job(shared: Shared, job: Job) -> dict:
    """Play one job; its row of results.csv, as text. A module-level function: workers call it by
    name. A job that fails says which one it was (the rows finished before it stay in the folder)."""
    scenario = shared.scenarios[job.index]
    try:
        policy = shared.policies.get(job.controller)
        controller = make_controller(job.controller, policy.local_path() if policy else None, job.time_limit)
        with _torch_on_one_thread():
            episode = run_case(controller, scenario, job.seed + job.position)
        validated = validation(episode.record, scenario) if job.validate else ""
    except Exception as err:
        raise RuntimeError(f"{job.controller} on {job.suite} {job.case} seed {job.seed}: {err}") from err
    return episode_row(job, episode, validated)


def episode_row(job: Job, episode: Episode, validated: str = "") -> dict:
    """The row of one played job, every value as results.csv holds it."""
    scenario = episode.world.scenario
    ticks = np.asarray(episode.tick_seconds) * 1000.0
    p50, p99 = np.percentile(ticks, [50, 99]) if len(ticks) else (math.nan, math.nan)
    mean, most = (ticks.mean(), ticks.max()) if len(ticks) else (math.nan, math.nan)
    row = {**episode.metrics.row(), **episode.facts, "seed": job.seed, "suite": job.suite,
           "map": scenario.map.name or _stem(scenario.map.path), "tick_ms_p50": p50, "tick_ms_p99": p99,
           "tick_ms_mean": mean, "tick_ms_max": most, "validated": validated}
    return {k: cell_text(row[k]) for k in RESULT_COLUMNS}


def validation(record: dict, scenario: Scenario) -> str:
    """The validator's verdict on one trajectories record: ``confirmed``, ``refuted: <the first
    problem>`` or ``not a success`` (a failure has nothing to confirm). Paths in the record are
    as the user gave them (relative ones to the folder the benchmark started in); a worker on
    another machine may not have the files the record names: then the map and the scenario are
    written to a temporary folder first (the record carries them by path, the job by content)."""
    from .validate import resolve, validate_case

    with tempfile.TemporaryDirectory(prefix="mappohr-validate-") as folder:
        if not (record.get("map") and Path(record["map"]).is_file()):
            record = {**record, "map": str(save_map(scenario.map, Path(folder) / "map.map"))}
        if record.get("scenario"):
            found = resolve(record["scenario"], Path.cwd())
            if not found.is_file():
                here = replace(scenario, map=replace(scenario.map, path=Path(record["map"]).resolve()))
                found = save_scenario(here, Path(folder) / "scenario.toml")
            record = {**record, "scenario": str(found.resolve())}
        report = validate_case(record, Path(folder))
    if not report.claimed_success:
        return NOT_A_SUCCESS
    return f"{REFUTED}: {report.problems[0]}" if report.problems else CONFIRMED


@contextmanager
def _torch_on_one_thread():
    """Torch, where the controller loaded it, on one thread for the job, as it was afterwards:
    workers side by side each use one core, and a tick's time is one core's."""
    torch = sys.modules.get("torch")
    if torch is None:
        yield
        return
    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    try:
        yield
    finally:
        torch.set_num_threads(threads)


def _stem(path: Path | None) -> str:
    return path.stem if path else ""


# --- the folder: rows, options, resume --------------------------------------------------------

def read_results(path: Path) -> dict[tuple, dict]:
    """The rows of a results.csv by key; a file with other columns is refused."""
    if not path.exists():
        return {}
    with open(path, newline="", encoding="utf-8") as handle:
        reader = csv.DictReader(handle)
        if tuple(reader.fieldnames or ()) != RESULT_COLUMNS:
            raise InputError.one(path, "", "not a benchmark's results (other columns): use another --out")
        return {tuple(row[k] for k in KEY): row for row in reader}


def write_results(path: Path, rows: Iterable[dict]) -> Path:
    """Every row, sorted by controller, suite, case and seed, written atomically."""
    ordered = sorted(rows, key=lambda r: (r["controller"], r["suite"], r["case"], int(r["seed"])))
    return atomic_write_text(path, csv_text(RESULT_COLUMNS, ordered))


def case_digest(scenario: Scenario) -> str:
    """A fingerprint of what a case is (map, footprint, distance, connectivity, agents), not of
    where its file is: a resumed benchmark checks that its cases are still the ones of its rows."""
    what = repr((scenario.map.digest, scenario.footprint.vertices, scenario.footprint.turns,
                 scenario.safety_distance, scenario.connectivity, scenario.agents))
    return hashlib.sha1(what.encode()).hexdigest()


def read_options(out: Path) -> dict:
    """``out/benchmark.json``, or empty options for a new folder; a results.csv without it is
    not a benchmark's folder."""
    path = out / OPTIONS_FILE
    empty = {"time_limits": {}, "policies": {}, "cases": {}}
    if not path.exists():
        if (out / RESULTS_FILE).exists():
            raise InputError.one(out / RESULTS_FILE, "", f"there is no {OPTIONS_FILE} beside it: not a benchmark's "
                                 "folder; use another --out")
        return empty
    try:
        options = json.loads(path.read_text(encoding="utf-8"))
    except ValueError as err:
        raise InputError.one(path, "", f"not a benchmark's options file: {err}") from None
    if not (isinstance(options, dict) and all(isinstance(options.get(k, {}), dict) for k in empty)):
        raise InputError.one(path, "", f"not a benchmark's options file: expected {', '.join(empty)}")
    return {**empty, **options}


def check_options(options: dict, out: Path, settings: BenchmarkSettings, suites: Mapping[str, Sequence[Scenario]],
                  policies: Mapping[str, Policy], rows: Mapping[tuple, dict]) -> dict:
    """``options`` (those of ``out/benchmark.json``) merged with this run's, or an error naming every
    difference that would make rows in the folder another benchmark's: a solver's time limit, a
    learned controller's policy file, a case whose content changed. Where the folder has no row
    that depends on it, this run's value simply replaces the old one."""
    controllers = {r["controller"] for r in rows.values()}
    cases = {(r["suite"], r["case"]) for r in rows.values()}
    problems = []

    def agree(recorded: dict, name: str, value, has_rows: bool, problem: str) -> None:
        if has_rows and recorded.get(name, value) != value:
            problems.append(problem.format(old=recorded[name]))
        else:
            recorded[name] = value

    for name, limit in time_limits(settings.controllers, settings.time_limit).items():
        agree(options["time_limits"], name, limit, name in controllers,
              f"--time-limit: the rows of {name} in {out} were run with {{old:g}} s, this run asks {limit:g} s: "
              "use another --out, or the same limit")
    for name, policy in policies.items():
        agree(options["policies"], name, policy.digest, name in controllers,
              f"--checkpoint: the rows of {name} in {out} were played by another policy file than {policy.path}: "
              "use another --out, or that file")
    for suite, scenarios in suites.items():
        for scenario in scenarios:
            agree(options["cases"].setdefault(suite, {}), scenario.name, case_digest(scenario),
                  (suite, scenario.name) in cases,
                  f"--cases: {suite}: case {scenario.name} is not the case of the rows in {out} (its content "
                  f"changed): use another --out, or delete its rows")
    if problems:
        raise InputError(problems)
    return options


# --- the run ----------------------------------------------------------------------------------

def check_settings(settings: BenchmarkSettings) -> None:
    """Every flag, before anything runs: one line per problem, and every controller built once
    (an unknown name, a controller needing a checkpoint, fail now rather than on a worker)."""
    problems = []
    if not settings.controllers:
        problems.append("--controllers: expected at least one controller")
    doubled = sorted({c for c in settings.controllers if settings.controllers.count(c) > 1})
    if doubled:
        problems.append(f"--controllers: named twice: {', '.join(doubled)}")
    if settings.seeds < 1:
        problems.append(f"--seeds: expected at least 1, got {settings.seeds}")
    limit = settings.time_limit
    if limit is not None and not (math.isfinite(limit) and limit > 0):
        problems.append(f"--time-limit: expected a finite number of seconds > 0, got {limit:g}")
    if settings.out.exists() and not settings.out.is_dir():
        problems.append(f"--out: {settings.out} is a file, not a folder")
    elif any(p.exists() and not p.is_dir() for p in settings.out.parents):
        problems.append(f"--out: {settings.out} lies under a file, not a folder")
    usable = limit if limit is not None and math.isfinite(limit) and limit > 0 else None
    for name in dict.fromkeys(settings.controllers):
        try:
            make_controller(name, settings.checkpoints.get(name), time_limits([name], usable).get(name))
        except ValueError as err:
            flag = "--checkpoint" if name in settings.checkpoints else "--controllers"
            problems.append(f"{flag}: {err}".replace("give --checkpoint FILE", f"give --checkpoint {name}=FILE"))
    problems += [f"--checkpoint: {name} is not one of --controllers" for name in settings.checkpoints
                 if name not in settings.controllers]
    if limit is not None and not any(controller_spec(c).takes_time_limit for c in settings.controllers
                                     if _known(c)):
        takers = ", ".join(controllers_taking("takes_time_limit"))
        problems.append(f"--time-limit: none of the controllers takes it (only {takers} do)")
    if problems:
        raise InputError(problems)


def _known(name: str) -> bool:
    try:
        controller_spec(name)
        return True
    except ValueError:
        return False


def benchmark(settings: BenchmarkSettings) -> Benchmark:
    """Run the jobs not yet in ``settings.out``, then write the summary and the figure."""
    check_settings(settings)
    suites = load_suites(settings.cases, settings.scen_agents)
    out = settings.out
    options = read_options(out)
    rows = read_results(out / RESULTS_FILE)
    files = policies(settings.controllers, settings.checkpoints)
    options = check_options(options, out, settings, suites, files, rows)
    out.mkdir(parents=True, exist_ok=True)
    atomic_write_text(out / OPTIONS_FILE, json.dumps(options, indent=1, sort_keys=True))
    jobs = plan_jobs(settings, suites)
    todo = [job for job in jobs if job.key not in rows or (settings.validate and not rows[job.key]["validated"])]
    shared = Shared(tuple(scenario for cases in suites.values() for scenario in cases), files)
    written = time.monotonic()
    try:
        with tqdm(total=len(todo), desc="benchmark", unit="episode", disable=not settings.progress) as bar:
            for i, row in run_jobs(run_job, todo, settings.execution, shared):
                rows[todo[i].key] = row
                if time.monotonic() - written >= WRITE_EVERY:  # rewriting thousands of rows per job would cost
                    write_results(out / RESULTS_FILE, rows.values())
                    written = time.monotonic()
                bar.set_postfix_str(f"{row['controller']} {row['suite']} {row['case']} seed {row['seed']}",
                                    refresh=False)
                bar.update()
    finally:  # finished, failed or interrupted: every row that came back is kept
        write_results(out / RESULTS_FILE, rows.values())
    asked = [rows[job.key] for job in sorted(jobs, key=lambda j: (j.controller, j.suite, j.case, j.seed))]
    summary = summarize(asked, settings.controllers, list(suites))
    files = [out / RESULTS_FILE, write_summary(out / "summary.csv", summary),
             atomic_write_text(out / "summary.md", summary_markdown(summary)),
             figure(asked, settings.controllers, out / "benchmark.png")]
    record = {**run_record(command_line(settings)), "ran": len(todo), "kept": len(jobs) - len(todo),
              "summary": summary}
    files.append(write_record(out / "record.json", record))
    return Benchmark(out, asked, summary, len(todo), len(jobs) - len(todo), files)


def command_line(settings: BenchmarkSettings) -> list[str]:
    """The ``mappohr benchmark`` line that asks what ``settings`` ask: the command of its record."""
    line = ["mappohr", "benchmark", "--controllers", ",".join(settings.controllers), "--cases", *settings.cases,
            "--out", str(settings.out), "--seeds", str(settings.seeds)]
    line += ["--time-limit", f"{settings.time_limit:g}"] if settings.time_limit is not None else []
    line += (["--cluster", settings.execution.cluster] if settings.execution.cluster
             else ["--workers", str(settings.execution.workers)])
    line += [part for name, path in settings.checkpoints.items() for part in ("--checkpoint", f"{name}={path}")]
    line += ["--agents", str(settings.scen_agents)] if settings.scen_agents is not None else []
    return line + (["--validate"] if settings.validate else [])


# --- the summary ------------------------------------------------------------------------------

def solved(row: Mapping[str, str]) -> bool:
    """A success that the validator, where it ran, did not refute."""
    return row["success"] == "1" and not row["validated"].startswith(REFUTED)


def summarize(rows: Sequence[Mapping[str, str]], controllers: Sequence[str], suites: Sequence[str]) -> list[dict]:
    """Per controller x suite (in the given orders), from rows as results.csv holds them."""
    summary = []
    for suite in suites:
        of_suite = [r for r in rows if r["suite"] == suite]
        common = _common_set(of_suite, controllers)
        for controller in controllers:
            mine = [r for r in of_suite if r["controller"] == controller]
            if not mine:
                continue
            shared = [r for r in mine if (r["case"], r["seed"]) in common]
            agents = sorted({int(r["n_agents"]) for r in mine})
            successes = sum(solved(r) for r in mine)
            summary.append({
                "controller": controller, "suite": suite,
                "agents": str(agents[0]) if len(agents) == 1 else f"{agents[0]}-{agents[-1]}",
                "episodes": len(mine), "successes": successes, "success_rate": successes / len(mine),
                **{k: _mean(mine, k) for k in ("added", "waiting", "total")},
                "common_episodes": len(shared),
                **{f"common_{k}": _mean(shared, k) for k in ("added", "waiting", "total")},
                "solve_s_median": _median(mine, "solve_s"),
                "tick_ms_p50": _median(mine, "tick_ms_p50"), "tick_ms_p99": _median(mine, "tick_ms_p99"),
                # The mean of the episodes' means, and the longest tick of any of them.
                "tick_ms_mean": _mean(mine, "tick_ms_mean"), "tick_ms_max": max(_values(mine, "tick_ms_max"),
                                                                                default=math.nan),
            })
    return summary


def _common_set(rows: Sequence[Mapping[str, str]], controllers: Sequence[str]) -> set[tuple[str, str]]:
    """The (case, seed) episodes that every controller solved, of those that solved any."""
    solved_by: dict[tuple[str, str], set[str]] = {}
    for r in rows:
        if solved(r) and r["controller"] in controllers:
            solved_by.setdefault((r["case"], r["seed"]), set()).add(r["controller"])
    solvers = set().union(*solved_by.values())
    return {episode for episode, who in solved_by.items() if who == solvers}


def _values(rows: Sequence[Mapping[str, str]], column: str) -> list[float]:
    return [float(r[column]) for r in rows if r[column] != ""]


def _mean(rows, column: str) -> float:
    values = _values(rows, column)
    return float(np.mean(values)) if values else math.nan


def _median(rows, column: str) -> float:
    values = _values(rows, column)
    return float(np.median(values)) if values else math.nan


def write_summary(path: Path, summary: Sequence[dict]) -> Path:
    """summary.csv, atomically; empty cells where there is nothing to average."""
    return atomic_write_text(path, csv_text(SUMMARY_COLUMNS, summary))


def summary_markdown(summary: Sequence[dict]) -> str:
    """The summary as a Markdown table, with a line on what the columns are."""
    lines = ["| controller | suite | agents | success | Added | Waiting | Total | common | Added | Waiting | Total "
             "| solve s | tick ms p50 | p99 | mean | max |", "|" + "---|" * 16]
    for r in summary:
        lines.append(f"| {r['controller']} | {r['suite']} | {r['agents']} | {r['successes']}/{r['episodes']} "
                     f"({r['success_rate']:.0%}) | {_f(r['added'], 2)} | {_f(r['waiting'], 1)} | {_f(r['total'], 2)} "
                     f"| {r['common_episodes']} | {_f(r['common_added'], 2)} | {_f(r['common_waiting'], 1)} "
                     f"| {_f(r['common_total'], 2)} | {_f(r['solve_s_median'], 3)} | {_f(r['tick_ms_p50'], 3)} "
                     f"| {_f(r['tick_ms_p99'], 3)} | {_f(r['tick_ms_mean'], 3)} | {_f(r['tick_ms_max'], 1)} |")
    lines += ["", "Means over every episode (a failure costs what docs/model.md#metrics says), then over the "
                  "common set: the episodes (case and seed) that every controller solved (of those that solved any). solve s: the median of an "
                  "offline solver's seconds; tick ms: the medians over the episodes of each one's p50 and p99 "
                  "of the time to choose every agent's action, the mean of their means and the longest tick."]
    return "\n".join(lines) + "\n"


def _f(value: float, digits: int) -> str:
    return "-" if math.isnan(value) else f"{value:.{digits}f}"


# --- the figure -------------------------------------------------------------------------------

def by_agents(rows: Sequence[Mapping[str, str]], controller: str) -> dict[str, np.ndarray]:
    """A controller's figures per number of agents (every suite together): the agent counts,
    the success rate, the mean Total and the medians of the episodes' tick p50 and p99."""
    mine = [r for r in rows if r["controller"] == controller]
    counts = sorted({int(r["n_agents"]) for r in mine})
    groups = [[r for r in mine if int(r["n_agents"]) == n] for n in counts]
    return {"agents": np.array(counts), "success": np.array([np.mean([solved(r) for r in g]) for g in groups]),
            "total": np.array([_mean(g, "total") for g in groups]),
            "tick_p50": np.array([_median(g, "tick_ms_p50") for g in groups]),
            "tick_p99": np.array([_median(g, "tick_ms_p99") for g in groups])}


def figure(rows: Sequence[Mapping[str, str]], controllers: Sequence[str], out: Path) -> Path:
    """Success rate, mean Total and time per tick against the number of agents, one line per controller."""
    import matplotlib.pyplot as plt

    from .plots import COLOURS, save_figure

    from matplotlib.ticker import MaxNLocator

    fig, axes = plt.subplots(1, 3, figsize=(16, 4.5), dpi=100)
    for k, controller in enumerate(controllers):
        data, colour = by_agents(rows, controller), COLOURS[k % len(COLOURS)]
        marker = MARKERS[k % len(MARKERS)]  # lines that coincide (two at 100 %) stay apart by their marks
        # Success rates often coincide (several at 100 %): each line is shifted a little sideways.
        dodge = (k - (len(controllers) - 1) / 2) * 0.06
        axes[0].plot(data["agents"] + dodge, data["success"], marker=marker, color=colour, label=controller)
        axes[1].plot(data["agents"], data["total"], marker=marker, color=colour, label=controller)
        axes[2].plot(data["agents"], data["tick_p50"], marker=marker, color=colour, label=f"{controller} p50")
        axes[2].plot(data["agents"], data["tick_p99"], marker=marker, linestyle="--", color=colour, alpha=0.6,
                     label=f"{controller} p99")
    axes[0].set_ylim(-0.05, 1.05)
    axes[2].set_yscale("log")
    titles = ("success rate", "mean Total (failures at their cost)", "time per tick for all agents (ms)")
    for ax, title in zip(axes, titles):
        ax.set_title(title, fontsize=10)
        ax.set_xlabel("agents")
        ax.xaxis.set_major_locator(MaxNLocator(integer=True))
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7)
    return save_figure(fig, out)
