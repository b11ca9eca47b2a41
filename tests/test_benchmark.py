"""mappohr benchmark: its jobs and their order, rows equal to evaluate's, resume, the same rows in
this process, in a pool and on a real Dask cluster of processes on 127.0.0.1, the summary
against a computation of its own from results.csv, and --validate refuting a doctored success."""

import copy
import csv
import json
import math
import os
import shutil
import subprocess
import sys
import time
from pathlib import Path

import pytest

import mappohr
import mappohr.benchmark as bench
from mappohr import load_map
from mappohr.benchmark import (RESULT_COLUMNS, SUMMARY_COLUMNS, TIME_COLUMNS, BenchmarkSettings, benchmark,
                               load_suites, plan_jobs)
from mappohr.cases import generate_cases, write_cases
from mappohr.cli import main
from mappohr.errors import InputError
from mappohr.evaluate import cell_text, evaluate
from mappohr.executors import connect

CONTROLLERS = ("dstar", "random", "pp", "mappohr")  # classic, seeded, offline, learned
SEEDS = 2


@pytest.fixture(scope="module")
def suites(tmp_path_factory):
    """Two small generated suites: two cases of 2 aircraft, two of 3 (one conflicting each)."""
    root = tmp_path_factory.mktemp("suites")
    grid = load_map("airport")
    write_cases(generate_cases(grid, 2, 2, 0.5, seed=3, min_length=10), root / "two")
    write_cases(generate_cases(grid, 3, 2, 0.5, seed=4, min_length=10), root / "three")
    return str(root / "two"), str(root / "three")


def settings(out, suites, **options) -> BenchmarkSettings:
    return BenchmarkSettings(options.pop("controllers", CONTROLLERS), tuple(suites), Path(out),
                             options.pop("seeds", SEEDS), **options)


def read_rows(path) -> list[dict]:
    with open(path, newline="") as handle:
        return list(csv.DictReader(handle))


def key(row) -> tuple:
    return row["controller"], row["suite"], row["case"], row["seed"]


def timeless(rows) -> list[dict]:
    """The rows without the measured times: what the seeds fix."""
    return [{k: v for k, v in row.items() if k not in TIME_COLUMNS} for row in rows]


@pytest.fixture(scope="module")
def local(suites, tmp_path_factory):
    """The reference run: in this process, one job after another."""
    out = tmp_path_factory.mktemp("local")
    result = benchmark(settings(out, suites))
    return out, result


@pytest.mark.slow
def test_jobs_cover_every_controller_case_and_seed_longest_first(suites, local):
    jobs = plan_jobs(settings("unused", suites), load_suites(suites))
    assert len(jobs) == len(CONTROLLERS) * 4 * SEEDS == len({job.key for job in jobs})
    costs = [job.agents * job.tick_limit for job in jobs]
    assert costs == sorted(costs, reverse=True) and len(set(costs)) > 1
    # Equal costs keep the order controller, suite, case, seed as given (a stable sort).
    given = [(CONTROLLERS.index(j.controller), suites.index(j.suite), j.position, j.seed) for j in jobs]
    for a, b, ca, cb in zip(given, given[1:], costs, costs[1:]):
        assert ca > cb or a < b
    # The tick limit the order uses is the episode's: an episode that ran out of time ran that many ticks.
    out, _ = local
    rows = {key(r): r for r in read_rows(out / "results.csv")}
    timed_out = [j for j in jobs if rows[j.key]["reason"] == "tick_limit"]
    assert timed_out and all(int(rows[j.key]["ticks"]) == j.tick_limit for j in timed_out)
    assert all(int(rows[j.key]["n_agents"]) == j.agents for j in jobs)


@pytest.mark.slow
def test_a_row_is_evaluates_row_of_the_case_with_the_seed_s_plus_i(suites, local):
    out, result = local
    rows = read_rows(out / "results.csv")
    assert tuple(rows[0]) == RESULT_COLUMNS and len(rows) == len(CONTROLLERS) * 4 * SEEDS
    assert result.ran == len(rows) and result.kept == 0
    for row in rows:
        assert (row["reason"] == "goal") == (row["success"] == "1"), row
        assert row["reason"] in ("goal", "collision", "decision_cap", "tick_limit", "stuck"), row
        assert (row["solve_s"] != "") == (row["controller"] == "pp")
        p50, p99, mean, most = (float(row[f"tick_ms_{k}"]) for k in ("p50", "p99", "mean", "max"))
        assert most >= p99 >= p50 > 0 and most >= mean > 0
        assert row["map"] == "airport" and row["validated"] == ""
    assert {r["reason"] for r in rows if r["controller"] == "random"} != {"goal"}
    seed = 1
    for controller in CONTROLLERS:
        for suite in suites:
            evaluation = evaluate(controller, suite, seed=seed)
            expected = [{k: cell_text(v) for k, v in r.row().items()} for r in evaluation.rows]
            mine = [{k: r[k] for k in expected[0]} for r in rows
                    if (r["controller"], r["suite"], r["seed"]) == (controller, suite, str(seed))]
            assert timeless(mine) == timeless(expected), (controller, suite)
    for name in ("summary.csv", "summary.md", "benchmark.png"):
        assert (out / name).stat().st_size > 0


@pytest.mark.slow
def test_resume_runs_only_the_missing_rows_and_keeps_the_others(suites, local, tmp_path, monkeypatch):
    original, _ = local
    out = shutil.copytree(original, tmp_path / "out")
    rows = read_rows(out / "results.csv")
    removed = [rows[1], rows[10], rows[-1]]
    kept = [r for r in rows if r not in removed]
    bench.write_results(out / "results.csv", kept)
    ran = []

    def counting(scenarios, job):
        ran.append(job.key)
        return run_job(scenarios, job)

    run_job = bench.run_job
    monkeypatch.setattr(bench, "run_job", counting)
    result = benchmark(settings(out, suites))
    assert sorted(ran) == sorted(key(r) for r in removed)
    assert (result.ran, result.kept) == (3, len(kept))
    again = read_rows(out / "results.csv")
    by_key = {key(r): r for r in again}
    assert [by_key[key(r)] for r in kept] == kept, "kept rows are kept as they were, times and all"
    assert timeless(again) == timeless(rows), "the rerun rows are the same but for the times"
    # Run once more: nothing left to run.
    ran.clear()
    assert benchmark(settings(out, suites)).ran == 0 and not ran


def test_a_failing_job_names_itself_and_the_rows_before_it_stay(suites, tmp_path, monkeypatch):
    real_run_case, played = bench.run_case, []

    def run_case(controller, scenario, seed):
        if len(played) == 2:
            raise ValueError("a bug")
        played.append(scenario.name)
        return real_run_case(controller, scenario, seed)

    monkeypatch.setattr(bench, "run_case", run_case)
    with pytest.raises(RuntimeError, match=r"^dstar on .*three case-0\d seed 0: a bug$"):
        benchmark(settings(tmp_path, suites, controllers=("dstar",), seeds=1))
    assert sorted(r["case"] for r in read_rows(tmp_path / "results.csv")) == sorted(played)


def rows_of_the_first_seed(original: Path, rows: list[dict]) -> list[dict]:
    """The reference run's rows of the episodes in ``rows``, a run of its first seed only (the
    runs in other processes play half the episodes: each process costs seconds to start)."""
    assert len(rows) == len(CONTROLLERS) * 4, "every controller on every case, once"
    played = {key(row) for row in rows}
    return [row for row in read_rows(original / "results.csv") if key(row) in played]


@pytest.mark.slow
def test_two_local_workers_give_the_rows_of_one(suites, local, tmp_path):
    original, _ = local
    argv = ["benchmark", "--controllers", ",".join(CONTROLLERS), "--cases", *suites, "--out", str(tmp_path),
            "--seeds", "1", "--workers", "2"]
    assert main(argv) == 0
    rows = read_rows(tmp_path / "results.csv")
    assert timeless(rows) == timeless(rows_of_the_first_seed(original, rows))


@pytest.mark.slow
def test_the_summary_is_what_results_csv_gives(suites, local):
    out, result = local
    rows = read_rows(out / "results.csv")
    summary = read_rows(out / "summary.csv")
    assert tuple(summary[0]) == SUMMARY_COLUMNS and len(summary) == len(CONTROLLERS) * len(suites)
    for suite in suites:
        solved_by = {c: {(r["case"], r["seed"]) for r in rows if r["suite"] == suite and r["controller"] == c
                         and r["success"] == "1"} for c in CONTROLLERS}
        common = set.intersection(*(episodes for episodes in solved_by.values() if episodes))
        for controller in CONTROLLERS:
            line = next(s for s in summary if (s["controller"], s["suite"]) == (controller, suite))
            mine = [r for r in rows if r["suite"] == suite and r["controller"] == controller]
            assert int(line["episodes"]) == len(mine) == 2 * SEEDS
            assert int(line["successes"]) == len(solved_by[controller])
            assert float(line["success_rate"]) == pytest.approx(len(solved_by[controller]) / len(mine))
            for column in ("added", "waiting", "total"):
                assert float(line[column]) == pytest.approx(sum(float(r[column]) for r in mine) / len(mine), abs=1e-5)
                shared = [float(r[column]) for r in mine if (r["case"], r["seed"]) in common]
                if shared:
                    assert float(line[f"common_{column}"]) == pytest.approx(sum(shared) / len(shared), abs=1e-5)
                else:
                    assert line[f"common_{column}"] == ""
            assert int(line["common_episodes"]) == len(common)
            p50 = sorted(float(r["tick_ms_p50"]) for r in mine)
            assert float(line["tick_ms_p50"]) == pytest.approx((p50[1] + p50[2]) / 2, abs=1e-5)  # four episodes
            assert float(line["tick_ms_mean"]) == pytest.approx(sum(float(r["tick_ms_mean"]) for r in mine) / 4,
                                                                abs=1e-5)
            assert float(line["tick_ms_max"]) == pytest.approx(max(float(r["tick_ms_max"]) for r in mine), abs=1e-5)
            assert (line["solve_s_median"] != "") == (controller == "pp")
            assert line["agents"] == ("2" if suite == suites[0] else "3")
    markdown = (out / "summary.md").read_text()
    assert markdown.startswith("| controller | suite |") and markdown.count(f"| {suites[0]} |") == len(CONTROLLERS)


def teleport(record):
    """A doctored trajectory: agent 0 jumps three cells at tick 5; the case still claims success."""
    fake = copy.deepcopy(record)
    fake["agents"][0]["states"][5][1] += 3
    return fake


@pytest.mark.slow
def test_validate_confirms_real_successes_and_refutes_a_doctored_one(suites, tmp_path, monkeypatch):
    real_run_case = bench.run_case
    doctored = []

    def run_case(controller, scenario, seed):
        episode = real_run_case(controller, scenario, seed)
        if scenario.name == "case-00" and episode.metrics.success:
            episode.record = teleport(episode.record)
            doctored.append(scenario.name)
        return episode

    options = dict(controllers=("dstar",), seeds=1)
    assert benchmark(settings(tmp_path, suites[:1], **options)).ran == 2
    assert {r["validated"] for r in read_rows(tmp_path / "results.csv")} == {""}
    monkeypatch.setattr(bench, "run_case", run_case)
    result = benchmark(settings(tmp_path, suites[:1], validate=True, **options))
    assert result.ran == 2, "rows without a validation are run again when --validate asks for one"
    rows = {r["case"]: r for r in read_rows(tmp_path / "results.csv")}
    assert doctored == ["case-00"]
    assert rows["case-00"]["success"] == "1"  # what the environment said; the summary overrules it
    assert rows["case-00"]["validated"].startswith("refuted: agent 0: tick 4 -> 5")
    assert rows["case-01"]["validated"] == "confirmed"
    line = result.summary[0]
    assert (line["successes"], line["episodes"], line["common_episodes"]) == (1, 2, 1)
    assert line["common_total"] == pytest.approx(float(rows["case-01"]["total"]), abs=1e-5)


@pytest.mark.slow
def test_validate_finds_cases_given_by_a_relative_path_or_not_on_the_worker(suites, tmp_path, monkeypatch):
    """Regression: cases named relative to the folder the benchmark starts in were looked for
    in the validator's temporary folder, and every success was refuted (FileNotFoundError)."""
    monkeypatch.chdir(Path(suites[0]).parent)
    result = benchmark(settings(tmp_path, ("two",), controllers=("pp",), seeds=1, validate=True))
    assert [r["validated"] for r in read_rows(tmp_path / "results.csv")] == ["confirmed", "confirmed"]
    # A worker on another machine has neither file: the job's copies are validated instead.
    scenario = load_suites(("two",))["two"][0]
    episode = bench.run_case(bench.make_controller("pp"), scenario, 0)
    away = {**episode.record, "map": "/nowhere/airport.map", "scenario": "/nowhere/case-00.toml"}
    assert bench.validation(away, scenario) == "confirmed"
    assert bench.validation({**away, "agents": teleport(away)["agents"]}, scenario).startswith("refuted")
    assert result.ran == 2


@pytest.mark.slow
def test_a_folder_of_another_benchmark_is_refused(suites, local, tmp_path):
    original, _ = local
    out = shutil.copytree(original, tmp_path / "out")
    with pytest.raises(InputError, match=r"--time-limit: the rows of pp .* 60 s, this run asks 30 s"):
        benchmark(settings(out, suites, time_limit=30.0))
    # A case whose content changed under the same name.
    folder = shutil.copytree(suites[0], tmp_path / "suite")
    first = settings(tmp_path / "changed", [str(folder)], controllers=("dstar",), seeds=1)
    benchmark(first)
    shutil.copy(Path(suites[1]) / "case-00.toml", folder / "case-00.toml")
    with pytest.raises(InputError, match="case case-00 is not the case of the rows"):
        benchmark(first)
    # An option binds only where rows depend on it: a run that recorded pp's limit but left no row of pp.
    fresh = tmp_path / "fresh"
    fresh.mkdir()
    (fresh / "benchmark.json").write_text(json.dumps({"time_limits": {"pp": 60.0}, "policies": {}, "cases": {}}))
    assert benchmark(settings(fresh, suites[:1], controllers=("pp",), seeds=1, time_limit=30.0)).ran == 2
    assert json.loads((fresh / "benchmark.json").read_text())["time_limits"] == {"pp": 30.0}
    with pytest.raises(InputError, match="were run with 30 s, this run asks 20 s"):
        benchmark(settings(fresh, suites[:1], controllers=("pp",), seeds=1, time_limit=20.0))
    (tmp_path / "evaluated").mkdir()
    (tmp_path / "evaluated" / "results.csv").write_text("case,controller\n")
    with pytest.raises(InputError, match="no benchmark.json beside it"):
        benchmark(settings(tmp_path / "evaluated", suites, controllers=("dstar",)))


@pytest.mark.slow
def test_a_checkpoint_travels_with_the_jobs_and_binds_the_folder(tmp_path, capsys):
    from mappohr.learn.registry import shipped_policy

    copy = tmp_path / "copy.pt"
    shutil.copy(shipped_policy("mappohr"), copy)
    base = ["benchmark", "--controllers", "mappohr", "--cases", "airport-examples"]
    assert main(base + ["--out", str(tmp_path / "shipped")]) == 0
    assert main(base + ["--out", str(tmp_path / "given"), "--checkpoint", f"mappohr={copy}"]) == 0
    shipped, given = (read_rows(tmp_path / name / "results.csv") for name in ("shipped", "given"))
    assert timeless(shipped) == timeless(given) and len(given) == 2
    options = json.loads((tmp_path / "given" / "benchmark.json").read_text())
    assert options["policies"]["mappohr"] == bench.Policy.read(copy).digest
    # Another policy file for rows played by this one is refused.
    other = tmp_path / "other.pt"
    other.write_bytes(copy.read_bytes() + b"another file")
    capsys.readouterr()
    assert main(base + ["--out", str(tmp_path / "given"), "--checkpoint", f"mappohr={other}"]) == 2
    assert "--checkpoint: the rows of mappohr" in capsys.readouterr().err
    # A worker without the file (another machine) plays a copy of the bytes the job carried.
    policy = bench.Policy.read(copy)
    copy.unlink()
    here = policy.local_path()
    assert here != str(copy) and Path(here).read_bytes() == policy.data


@pytest.mark.parametrize("flags, message", [
    (["--controllers", "dstar,nope"], "--controllers: unknown controller 'nope'"),
    (["--controllers", "dstar", "--seeds", "0"], "--seeds: expected a whole number from 1 to 1,000"),
    (["--controllers", "dstar", "--workers", "0"], "--workers: expected a whole number from 1 to 256"),
    (["--controllers", "pp", "--time-limit", "nan"], "--time-limit: expected a number greater than 0"),
    (["--controllers", "pp", "--time-limit", "-1"], "--time-limit: expected a number greater than 0"),
    (["--controllers", "dstar", "--time-limit", "5"], "--time-limit: none of the controllers takes it"),
    (["--controllers", "dstar", "--workers", "2", "--cluster", "tcp://127.0.0.1:1"], "--workers: the cluster has"),
    (["--controllers", "dstar", "--cases", "no-such-suite"], "no such file, folder or built-in suite"),
    (["--controllers", "mappoh"], "--controllers: no shipped policy for 'mappoh': give --checkpoint mappoh=FILE"),
    (["--controllers", "dstar", "--checkpoint", "dstar=x.pt"],
     "--checkpoint: controller 'dstar' takes no --checkpoint"),
    (["--controllers", "mappohr", "--checkpoint", "mappohr"], "--checkpoint: expected NAME=FILE"),
    (["--controllers", "mappohr", "--checkpoint", "mappohr=missing.pt"],
     "--checkpoint: missing.pt: no such checkpoint"),
])
def test_bad_flags_fail_in_one_line_without_running(flags, message, tmp_path, capsys):
    if "--cases" not in flags:
        flags = flags + ["--cases", "airport-examples"]
    assert main(["benchmark", "--out", str(tmp_path / "out"), *flags]) == 2
    err = capsys.readouterr().err
    assert message in err and "Traceback" not in err and len(err.strip().splitlines()) == 1
    assert not (tmp_path / "out").exists()


def test_out_that_is_a_file_is_refused(tmp_path, capsys):
    (tmp_path / "file").write_text("")
    assert main(["benchmark", "--controllers", "dstar", "--cases", "airport-examples", "--out",
                 str(tmp_path / "file")]) == 2
    assert "is a file, not a folder" in capsys.readouterr().err


def test_without_dask_the_cluster_asks_for_the_extra(monkeypatch):
    monkeypatch.setitem(sys.modules, "distributed", None)  # import distributed -> ImportError
    with pytest.raises(InputError, match=r'pip install "mappohr\[cluster\]"'):
        connect("tcp://127.0.0.1:1")


# --- a real Dask cluster: a scheduler and two workers as processes on 127.0.0.1 -------------------

def _stop(processes) -> None:
    for process in processes:
        if process.poll() is None:
            process.terminate()
    for process in processes:
        try:
            process.wait(timeout=10)
        except subprocess.TimeoutExpired:
            process.kill()
            process.wait(timeout=10)


@pytest.fixture
def cluster(tmp_path):
    """The scheduler's address; the processes are always stopped, whatever the test does."""
    env = {**os.environ, "PYTHONPATH": str(Path(mappohr.__file__).resolve().parents[1])}  # this code on the workers
    scheduler_file = tmp_path / "scheduler.json"
    log = open(tmp_path / "cluster.log", "w")
    processes = []
    try:
        processes.append(subprocess.Popen(
            [sys.executable, "-m", "distributed.cli.dask_scheduler", "--host", "127.0.0.1", "--port", "0",
             "--no-dashboard", "--scheduler-file", str(scheduler_file)], env=env, stdout=log, stderr=log))
        deadline = time.monotonic() + 60
        while not scheduler_file.exists() and time.monotonic() < deadline and processes[0].poll() is None:
            time.sleep(0.2)
        assert scheduler_file.exists(), (tmp_path / "cluster.log").read_text()
        address = json.loads(scheduler_file.read_text())["address"]
        assert address.startswith("tcp://127.0.0.1:")
        for _ in range(2):
            processes.append(subprocess.Popen(
                [sys.executable, "-m", "distributed.cli.dask_worker", address, "--nthreads", "1", "--no-nanny",
                 "--no-dashboard", "--host", "127.0.0.1", "--local-directory", str(tmp_path / "workers")],
                env=env, stdout=log, stderr=log))
        client = connect(address)
        try:
            client.wait_for_workers(2, timeout=60)
        finally:
            client.close()
        yield address
    finally:  # the workers first: one whose scheduler goes first waits 10 s for it before it exits
        _stop(processes[1:])
        _stop(processes[:1])
        log.close()


@pytest.mark.slow
def test_a_dask_cluster_gives_the_rows_of_the_local_run(suites, local, cluster, tmp_path, capsys):
    original, _ = local
    out = tmp_path / "out"
    argv = ["benchmark", "--controllers", ",".join(CONTROLLERS), "--cases", *suites, "--out", str(out),
            "--seeds", "1", "--cluster", cluster]
    assert main(argv) == 0
    assert f"on the Dask cluster at {cluster}" in capsys.readouterr().out
    rows = read_rows(out / "results.csv")
    assert timeless(rows) == timeless(rows_of_the_first_seed(original, rows))
    assert not math.isnan(float(read_rows(out / "summary.csv")[0]["success_rate"]))
