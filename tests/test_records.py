"""A run's record (mappohr.records): its header names the command, the commit, the date, the
machine and the software; mappohr benchmark writes one beside its results."""

import json
import os
import shlex
from datetime import datetime
from pathlib import Path

from mappohr.benchmark import BenchmarkSettings, benchmark, command_line
from mappohr.cli import build_parser
from mappohr.records import SOFTWARE, commit, run_record, write_record


def test_the_header_names_command_commit_date_machine_and_software():
    record = run_record(["mappohr", "benchmark", "--cases", "a b"])
    assert record["command"] == ["mappohr benchmark --cases 'a b'"]
    assert shlex.split(record["command"][0])[-1] == "a b"
    assert record["commit"] == commit() and record["commit"]
    assert datetime.fromisoformat(record["date"]).tzinfo is not None
    assert record["machine"]["cores"] == os.cpu_count() and record["machine"]["platform"]
    assert set(record["software"]) == {"python", "mappohr", *SOFTWARE}
    assert all(isinstance(v, str) and v for v in record["software"].values())


def test_outside_a_checkout_the_commit_is_unknown(tmp_path):
    assert commit(tmp_path) == "unknown"


def test_a_record_is_json_with_no_nan(tmp_path):
    path = write_record(tmp_path / "record.json", {"a": float("nan"), "b": [1.5, float("inf")], "c": {"d": 2}})
    assert json.loads(path.read_text()) == {"a": None, "b": [1.5, None], "c": {"d": 2}}
    assert not list(tmp_path.glob(".*.tmp"))


def test_benchmark_writes_its_record(tmp_path):
    settings = BenchmarkSettings(("follow",), ("airport-examples",), tmp_path / "out", seeds=1)
    result = benchmark(settings)
    record = json.loads((tmp_path / "out" / "record.json").read_text())
    assert tmp_path / "out" / "record.json" in result.files
    assert record["command"] == [shlex.join(command_line(settings))]
    assert record["machine"]["cores"] == os.cpu_count() and record["software"]["mappohr"]
    assert record["ran"] == 2 and record["kept"] == 0
    assert [row["controller"] for row in record["summary"]] == ["follow"]
    assert record["summary"][0]["episodes"] == 2
    assert record["summary"][0]["common_total"] is None  # nobody solved any: a mean over nothing
    # The command it names asks the same run of the command line.
    args = build_parser().parse_args(shlex.split(record["command"][0])[1:])
    assert (args.controllers, tuple(args.cases), Path(args.out), args.seeds) == ("follow", ("airport-examples",),
                                                                                 settings.out, 1)
    # A rerun keeps the rows and says so.
    again = json.loads(benchmark(settings).files[-1].read_text())
    assert (again["ran"], again["kept"]) == (0, 2)

