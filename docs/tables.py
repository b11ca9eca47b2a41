"""Make every published table from its run's record: ``python docs/tables.py [--check]``.

A record is ``docs/records/NAME.json``: the header of :func:`mappohr.records.run_record`
(``command``, a list of command lines; ``commit``, one, or one per part of the run; ``date``;
``machine.cores``; ``software``, or ``"not recorded"`` where the run did not record it), then the
run's results (``summary``: the rows of ``mappohr benchmark``'s record.json; ``data``: a report's
own JSON). Each table in README.md and docs/results.md stands between ``<!-- table: NAME -->`` and
``<!-- /table -->``; this script rewrites what is between them from :data:`TABLES`, and a caption
names the record, its commands, commit, date and cores. ``--check`` only compares (exit 1 when a
table differs); ``tests/test_docs.py`` does the same, and fails on any table outside the markers.

Every figure follows docs/model.md#metrics: a suite's Added, Planning, Waiting and Total are means
per case over all its cases (a failure at its cost); a column that shows anything else says so.
"""

from __future__ import annotations

import json
import os
import re
import sys
from pathlib import Path
from typing import Callable

DOCS = Path(__file__).resolve().parent
ROOT = DOCS.parent
RECORDS = DOCS / "records"
PAGES = (ROOT / "README.md", DOCS / "results.md")
BLOCK = re.compile(r"(<!-- table: ([\w-]+) -->\n)(.*?)(<!-- /table -->)", re.S)
NOT_RUN = "not run"

# The README's headline table: airport-test, every controller, as the paper compares them. Until
# it is rerun, it comes from the best record there is: the learning report's airport-test column
# (report-mappohr: the shipped mappohr, dstar, rules, random). To be replaced by one run on the
# final code:
#   mappohr benchmark --controllers follow,dstar,rules,random,mappohr,mappohr-n,cbs,pp,lacam,rhcr \
#       --cases airport-test --validate --out runs/headline
# then copy runs/headline/record.json to docs/records/headline.json, set HEADLINE = "headline" and
# run python docs/tables.py (airport_test_rows reads a benchmark's record as well).
HEADLINE = "headline"


def load(name: str) -> dict:
    """docs/records/NAME.json."""
    return json.loads((RECORDS / f"{name}.json").read_text(encoding="utf-8"))


# --- numbers --------------------------------------------------------------------------------------

def fixed(value: float | None, digits: int = 1) -> str:
    return "-" if value is None else f"{value:,.{digits}f}"


def rate(value: float) -> str:
    return f"{value:.2f}"


def table(header: list[str], rows: list[list[str]]) -> list[str]:
    return ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)] + ["| " + " | ".join(r) + " |" for r in rows]


# --- the rows of a suite, whatever the record -----------------------------------------------------

def per_case(figures: dict) -> dict:
    """A report's suite figures (sums over ``cases``) as means per case, with the success count."""
    cases = figures["cases"]
    return {"successes": figures["success"], "cases": cases,
            **{k: figures[k] / cases for k in ("added", "planning", "waiting", "total") if k in figures}}


def benchmark_rows(record: dict, suite: str, summary: list[dict] | None = None) -> dict[str, dict]:
    """A benchmark's summary rows of ``suite`` by controller, in the rows' order."""
    rows = summary if summary is not None else record["summary"]
    return {r["controller"]: {"successes": r["successes"], "cases": r["episodes"],
                              **{k: r[k] for k in ("added", "waiting", "total")}, "row": r}
            for r in rows if r["suite"] == suite}


def airport_test_rows(record: dict) -> dict[str, dict]:
    """Each controller's figures on airport-test, by a label, from a benchmark's record or the
    learning report's."""
    if "summary" in record:
        return {f"`{name}`": row for name, row in benchmark_rows(record, "airport-test").items()}
    data = record["data"]
    rows = {"`mappohr` (shipped policy)": per_case(data["shipped"]["airport-test"])}
    rows.update({f"`{name}`": per_case(suites["airport-test"]) for name, suites in data["baselines"].items()})
    return rows


def suite_table(rows: dict[str, dict]) -> list[str]:
    """controller, success, then the means per case that the rows have."""
    columns = [k for k in ("added", "planning", "waiting", "total") if all(k in r for r in rows.values())]
    digits = {"planning": 2}
    return table(["controller", "success", *(c.capitalize() for c in columns)],
                 [[name, f"{r['successes']}/{r['cases']}", *(fixed(r[c], digits.get(c, 1)) for c in columns)]
                  for name, r in rows.items()])


# --- the tables -----------------------------------------------------------------------------------

def headline(record: dict) -> list[str]:
    return suite_table(airport_test_rows(record))


def learning_report(record: dict) -> list[str]:
    data = record["data"]
    suites = ("validation", "airport-test", "unseen")
    rows = {"`mappohr`, shipped policy": data["shipped"]}
    for run in data["seeds"]:
        rows[f"`mappohr` retrained, seed {run['seed']}"] = run
    rows.update({f"`{name}`": figures for name, figures in data["baselines"].items()})
    header = ["planner"] + [part for s in ("validation", "`airport-test`", "unseen layouts")
                            for part in (f"{s}: success", "Total")]
    return table(header, [[name] + [part for s in suites for part in
                                    (f"{run[s]['success']}/{run[s]['cases']}", fixed(per_case(run[s])["total"]))]
                          for name, run in rows.items()])


def comparison(record: dict) -> list[str]:
    rows = record["data"]["rows"]
    return table(["planner", "seed", "success", "Added", "Planning", "Waiting", "Total"],
                 [[f"`{name}`", "-" if r["seed"] is None else str(r["seed"]), f"{r['success']}/{r['cases']}",
                   *(fixed(per_case(r)[k], 2 if k == "planning" else 1) for k in ("added", "planning", "waiting",
                                                                                  "total"))]
                  for name, r in rows.items()])


def comparison_seeds(record: dict) -> list[str]:
    learners = {name: r["per_seed"] for name, r in record["data"]["rows"].items() if "per_seed" in r}
    seeds = sorted({s["seed"] for runs in learners.values() for s in runs})
    return table(["planner", *(f"seed {s}: success · Total" for s in seeds)],
                 [[f"`{name}`", *(f"{s['success']}/{s['cases']} · {fixed(per_case(s)['total'])}" for s in runs)]
                  for name, runs in learners.items()])


ANY_N_LABELS = {"mappohr-n greedy (median)": "`mappohr-n` greedy, median of 3 seeds",
                "mappohr-n sampled (median)": "`mappohr-n` sampled, median of 9 runs",
                "seed 2 (best) greedy": "shipped (seed 2), greedy",
                "seed 2 (best) sampled": "shipped (seed 2), sampled, median of 3",
                "dstar": "`dstar`", "rhcr": "`rhcr`", "lacam": "`lacam` (3 s a case)"}


def any_n_columns(data: dict) -> list[str]:
    counts = sorted({int(key.rsplit("@ ", 1)[1]) for key in data["figures"] if key.rsplit("@ ", 1)[1].isdigit()})
    return [*(str(n) for n in counts), "airport-test"]


def any_n_header(data: dict, first: str) -> list[str]:
    return [first] + [f"N = {c}" if c.isdigit() else f"`{c}`" for c in any_n_columns(data)]


def cell(figures: dict | None) -> str:
    return NOT_RUN if figures is None else f"{rate(figures['success'])} · {fixed(figures['total'])}"


def mappohr_n(record: dict) -> list[str]:
    data = record["data"]
    return table(any_n_header(data, "planner"),
                 [[ANY_N_LABELS.get(key, key), *(cell(f) for f in row)] for key, row in data["table"].items()])


def mappohr_n_seeds(record: dict) -> list[str]:
    data = record["data"]
    seeds = [run["seed"] for run in data["runs"]]
    return table(any_n_header(data, "greedy, by training seed"),
                 [[f"seed {s}", *(cell(data["figures"].get(f"seed {s} @ {c}")) for c in any_n_columns(data))]
                  for s in seeds])


def mappohr_n_validation(record: dict) -> list[str]:
    data = record["data"]
    counts = sorted({int(key.rsplit("@ ", 1)[1]) for key in data["validation"]})
    return table(["training seed", "training seconds", *(f"validation N = {n}: success · Total" for n in counts),
                  "shipped"],
                 [[str(run["seed"]), fixed(run["seconds"], 0),
                   *(cell(data["validation"][f"seed {run['seed']} @ {n}"]) for n in counts),
                   "yes" if run["seed"] == data["best_seed"] else ""] for run in data["runs"]])


def mappohr_n_goals(record: dict) -> list[str]:
    return table(["goal", "met"], [[goal.replace("*", "\\*"), "yes" if met else "no"]
                                   for goal, met in record["data"]["goals"]])


def by_agents(summary: list[dict], controllers: list[str], show: Callable[[dict], str],
              suites: list[str] | None = None, measure: Callable[[str], str] | None = None) -> list[str]:
    """One row per controller, one column per suite (in the rows' order), ``show(row)`` in each
    cell; with ``measure``, a column saying what the cells of each controller are."""
    suites = suites or list(dict.fromkeys(r["suite"] for r in summary))
    found = {(r["controller"], r["suite"]): r for r in summary}
    agents = {r["suite"]: r["agents"] for r in summary}
    return table(["controller", *(["measure"] if measure else []), *(f"N = {agents[s]}" for s in suites)],
                 [[f"`{c}`", *([measure(c)] if measure else []),
                   *(show(found[c, s]) if (c, s) in found else NOT_RUN for s in suites)] for c in controllers])


def controllers_of(summary: list[dict]) -> list[str]:
    return list(dict.fromkeys(r["controller"] for r in summary))


def successes_and_total(r: dict) -> str:
    """One suite's cell: successes of episodes · mean Total."""
    return f"{r['successes']}/{r['episodes']} · {fixed(r['total'])}"


def success_and_total(record: dict) -> list[str]:
    """Successes and the mean Total over all the cases, by agent count."""
    summary = record["summary"]
    return by_agents(summary, controllers_of(summary), successes_and_total)


def common_set(summary: list[dict], controllers: list[str]) -> list[str]:
    """Mean Total over each suite's common set, for the suites that have one; a controller that
    solved none of the suite is not in its set ("-")."""
    suites = [s for s in dict.fromkeys(r["suite"] for r in summary)
              if any(r["suite"] == s and r["common_episodes"] for r in summary)]
    found = {(r["controller"], r["suite"]): r for r in summary}
    agents = {r["suite"]: r["agents"] for r in summary}
    size = {r["suite"]: r["common_episodes"] for r in summary if r["successes"]}
    return table(["controller", *(f"N = {agents[s]} ({size[s]} episode{'s' if size[s] != 1 else ''})"
                                  for s in suites)],
                 [[f"`{c}`", *(fixed(found[c, s]["common_total"]) if (c, s) in found and found[c, s]["successes"]
                               else "-" for s in suites)] for c in controllers if any(
                     found.get((c, s), {}).get("successes") for s in suites)])


def common(record: dict) -> list[str]:
    summary = record["summary"]
    return common_set(summary, controllers_of(summary))


def ms(value: float) -> str:
    """Three significant digits; a tick of seconds in whole milliseconds, not in powers of ten."""
    return f"{value:,.0f}" if value >= 1000 else f"{value:.3g}"


def tick_ms(r: dict, kinds: tuple[str, ...]) -> str:
    """An online controller's tick ms of ``kinds`` (p50, p99, mean, max), " / " between."""
    return " / ".join(ms(r[f"tick_ms_{k}"]) for k in kinds)


def times(summary: list[dict], controllers: list[str], suites: list[str] | None = None) -> list[str]:
    """An offline solver's median solving seconds, an online controller's tick ms p50 / p99 (and
    mean / max, in the records that have them)."""
    offline = {r["controller"] for r in summary if r["solve_s_median"] is not None}
    kinds = ("p50", "p99", "mean", "max") if all("tick_ms_max" in r for r in summary) else ("p50", "p99")

    def show(r: dict) -> str:
        if r["controller"] in offline:
            return f"{r['solve_s_median']:.2f}"
        return tick_ms(r, kinds)
    return by_agents(summary, controllers, show, suites,
                     lambda c: "solve s, median" if c in offline else f"tick ms, {' / '.join(kinds)}")


def thinking_times(record: dict) -> list[str]:
    summary = record["summary"]
    return times(summary, [c for c in controllers_of(summary) if c != "follow"])


def per_map(record: dict, show: Callable[[dict], str]) -> list[str]:
    """One row per map and controller, one column per agent count, ``show(row)`` in each cell."""
    summary = record["summary"]
    map_of = lambda row: Path(row["suite"]).name.rsplit("-", 1)[0]  # a suite given as a folder: its name
    maps = list(dict.fromkeys(map_of(r) for r in summary))
    counts = list(dict.fromkeys(r["agents"] for r in summary))
    found = {(map_of(r), r["controller"], r["agents"]): r for r in summary}
    return table(["map", "controller", *(f"N = {n}" for n in counts)],
                 [[m.upper(), f"`{c}`", *(show(found[m, c, n]) if (m, c, n) in found else NOT_RUN for n in counts)]
                  for m in maps for c in controllers_of(summary)])


def per_map_success(record: dict) -> list[str]:
    return per_map(record, successes_and_total)


def per_map_common(record: dict) -> list[str]:
    """Mean Total over each suite's common set (its size in brackets); "-" where it solved none."""
    return per_map(record, lambda r: f"{fixed(r['common_total'])} ({r['common_episodes']})" if r["successes"]
                   else "-")


def per_map_times(record: dict) -> list[str]:
    """An online controller's tick ms p99 / mean / max, an offline solver's median solve s."""
    return per_map(record, lambda r: f"{r['solve_s_median']:.2f} s" if r["solve_s_median"] is not None else
                   tick_ms(r, ("p99", "mean", "max")))


#: Each table by its marker name: (the record it is made from, how).
TABLES: dict[str, tuple[str, Callable[[dict], list[str]]]] = {
    "airport-test": (HEADLINE, headline),
    "learning-report": ("report-mappohr", learning_report),
    "comparison": ("comparison", comparison),
    "comparison-seeds": ("comparison", comparison_seeds),
    "mappohr-n": ("report-any-n", mappohr_n),
    "mappohr-n-seeds": ("report-any-n", mappohr_n_seeds),
    "mappohr-n-validation": ("report-any-n", mappohr_n_validation),
    "mappohr-n-goals": ("report-any-n", mappohr_n_goals),
    "lax-offline": ("lax-offline", success_and_total),
    "lax-offline-common": ("lax-offline", common),
    "lax-offline-times": ("lax-offline", thinking_times),
    "lax-online": ("lax-online", success_and_total),
    "lax-online-common": ("lax-online", common),
    "lax-online-times": ("lax-online", thinking_times),
    "pibt-online": ("pibt-online", success_and_total),
    "pibt-online-times": ("pibt-online", thinking_times),
    "pibt-pp-lacam-20s": ("pibt-pp-lacam-20s", per_map_success),
    "pibt-pp-lacam-20s-common": ("pibt-pp-lacam-20s", per_map_common),
    "pibt-pp-lacam-20s-times": ("pibt-pp-lacam-20s", per_map_times),
    "report-shield": ("report-shield", per_map_success),
    "report-shield-common": ("report-shield", per_map_common),
    "report-shield-times": ("report-shield", per_map_times),
    "shield-24-32": ("shield-24-32", per_map_success),
    "shield-24-32-common": ("shield-24-32", per_map_common),
    "true-scale-lax": ("true-scale-lax", success_and_total),
    "true-scale-lax-times": ("true-scale-lax", thinking_times),
    "true-scale-lax-paper": ("true-scale-lax-paper", success_and_total),
    "true-scale-lax-paper-times": ("true-scale-lax-paper", thinking_times),
    "true-scale-more": ("true-scale-more", per_map_success),
    "true-scale-more-times": ("true-scale-more", per_map_times),
    "mixed-lax": ("mixed-lax", success_and_total),
    "mixed-lax-times": ("mixed-lax", thinking_times),
}


# --- captions and pages ---------------------------------------------------------------------------

def short(commit: str) -> str:
    return commit[:7] if re.fullmatch(r"[0-9a-f]{40}(-dirty)?", commit) else commit


def caption(name: str, record: dict, page: Path) -> str:
    """Where a table comes from: the record (linked from ``page``), its commands, commit, date, cores."""
    link = Path(os.path.relpath(RECORDS / f"{name}.json", page.parent)).as_posix()
    commands = " and ".join(f"`{c}`" for c in record["command"]) if len(set(record["command"])) > 1 \
        else f"`{record['command'][0]}`" + (f" ({len(record['command'])} invocations)" if len(record["command"]) > 1
                                             else "")
    commit = record["commit"]
    at = (f"commit {short(commit)}" if isinstance(commit, str)
          else "commits " + ", ".join(f"{short(c)} ({what})" for what, c in commit.items()))
    cores = record["machine"]["cores"]
    software = "" if isinstance(record["software"], dict) else "; software versions not recorded"
    return (f"From the record [{name}]({link}): {commands}, at {at}, {record['date']}, "
            f"{cores} cores{software}.")


def render(table_name: str, page: Path) -> str:
    """The text between a table's markers on ``page``."""
    record_name, make = TABLES[table_name]
    record = load(record_name)
    return "\n".join(make(record)) + "\n\n" + caption(record_name, record, page) + "\n"


def rewrite(text: str, page: Path) -> str:
    """``text`` with every table between markers made again."""
    return BLOCK.sub(lambda m: m.group(1) + render(m.group(2), page) + m.group(4), text)


def main(argv: list[str]) -> int:
    check, stale = "--check" in argv, []
    for page in PAGES:
        text = page.read_text(encoding="utf-8")
        new = rewrite(text, page)
        if new != text:
            stale.append(page)
            if not check:
                page.write_text(new, encoding="utf-8")
    for page in stale:
        print(f"{page.relative_to(ROOT)}: {'out of date' if check else 'rewritten'}")
    return 1 if check and stale else 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
