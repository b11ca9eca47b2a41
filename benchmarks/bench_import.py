"""The OpenStreetMap import: seconds per airport, and what it made.

    PYTHONPATH=src python benchmarks/bench_import.py [--cell-m 5] [--repeat 3]

Imports each of the eight extracts of ``../shared/data/airports/osm`` ``--repeat`` times in this
process and prints, per airport, the fastest time (reading, projecting, rasterizing, the
network and the places), the map's size and the largest pavement network's share. The goal:
every import within 30 s (issue: true-scale airports).

Figures of 2026-12-24 at e96fdbd (2 cores, with a benchmark running on both), 5 m per cell::

    airport   seconds        size    cells  network  gates  stands  runways  holding
    atl          0.90     881x863   760303   0.9999    194       0        5        3
    clt          0.58     751x655   491905   1.0000    110     104        4       86
    den          1.54   1875x1601  3001875   0.9998    161     154        6       82
    dfw          1.73   1589x1185  1882965   0.9998    172     406        7      144
    iah          0.65   1206x1125  1356750   1.0000    156       7        5       41
    las          0.82     990x646   639540   0.9841    110     155        4       47
    lax          1.01    1083x503   544749   0.9823    146     287        4      180
    mia          0.82    1040x511   531440   0.9968    129     494        4      191

Every import takes under 2 s (a twentieth of the goal's 30 s), the largest network holds 98.2%
(LAX) to 100% of the pavement.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

from mappohr.maps.airports import import_airport

EXTRACTS = Path(__file__).resolve().parents[1].parent / "shared" / "data" / "airports" / "osm"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--cell-m", type=float, default=5.0)
    parser.add_argument("--repeat", type=int, default=3)
    args = parser.parse_args()
    files = sorted(EXTRACTS.glob("*.osm.json.gz"))
    if not files:
        raise SystemExit(f"no extracts in {EXTRACTS}: the shared data comes with the development checkout only")
    print(f"{'airport':8} {'seconds':>8} {'size':>11} {'cells':>8} {'network':>8} "
          f"{'gates':>6} {'stands':>7} {'runways':>8} {'holding':>8}")
    for path in files:
        best = float("inf")
        for _ in range(args.repeat):
            started = time.perf_counter()
            airport = import_airport(path, args.cell_m)
            best = min(best, time.perf_counter() - started)
        report = airport.report
        width, height = report["size"]
        places = report["places"]
        print(f"{path.name.split('.')[0]:8} {best:8.2f} {f'{width}x{height}':>11} {width * height:8d} "
              f"{report['largest_network']['share']:8.4f} {places['gates']:6d} {places['parking']:7d} "
              f"{places['runways']:8d} {places['holding']:8d}")


if __name__ == "__main__":
    main()
