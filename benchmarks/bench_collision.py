"""How long the collision model takes to build for the aircraft on the airport map.

    python benchmarks/bench_collision.py [--repeat 20]

Prints the median time (cold caches) of the configuration-space masks (8 headings) and of
the 64 offset masks, each beside a reference computed in the same run with scipy
(``ndimage.binary_dilation`` and ``signal.convolve2d``), whose results must agree.
"""

from __future__ import annotations

import argparse
import statistics
import time

import numpy as np
from scipy import ndimage, signal

from mappohr import Footprint, load_map
from mappohr.geometry import collision_raster, dilate, occupied_cells, offset_table


def median_ms(fn, repeat: int) -> tuple[float, object]:
    times, result = [], None
    for _ in range(repeat):
        occupied_cells.cache_clear()
        collision_raster.cache_clear()
        start = time.perf_counter()
        result = fn()
        times.append(time.perf_counter() - start)
    return 1e3 * statistics.median(times), result


def scipy_cspace(blocked, footprint, d):
    layers = []
    for h in range(8):
        raster = footprint.cells(h, d)
        m = int(np.abs(raster).max())
        structure = np.zeros((2 * m + 1, 2 * m + 1), bool)
        structure[m - raster[:, 1], m - raster[:, 0]] = True  # reflected: out[p] = any blocked[p + r]
        padded = np.pad(blocked, m, constant_values=True)
        layers.append(ndimage.binary_dilation(padded, structure)[m:-m, m:-m])
    return np.stack(layers)


def scipy_offsets(footprint, d):
    def image(cells, m):
        out = np.zeros((2 * m + 1, 2 * m + 1))
        out[cells[:, 1] + m, cells[:, 0] + m] = 1
        return out
    m = max(int(np.abs(footprint.cells(h, d)).max()) for h in range(8))
    table = np.zeros((8, 8, 4 * m + 1, 4 * m + 1), bool)
    for ha in range(8):
        for hb in range(8):
            for first, second in ((footprint.cells(ha, d), footprint.cells(hb, 0.0)),
                                  (footprint.cells(ha, 0.0), footprint.cells(hb, d))):
                # a - b over all pairs: convolve the first image with the reflected second.
                table[ha, hb] |= signal.convolve2d(image(first, m), image(second, m)[::-1, ::-1]) > 0.5
    return table


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--repeat", type=int, default=20)
    args = parser.parse_args()
    grid, plane, d = load_map("airport"), Footprint.preset("aircraft"), 1.0

    ours_ms, ours = median_ms(lambda: np.stack([dilate(grid.blocked, plane.cells(h, d)) for h in range(8)]), args.repeat)
    ref_ms, ref = median_ms(lambda: scipy_cspace(grid.blocked, plane, d), args.repeat)
    assert np.array_equal(ours, ref), "C-space differs from scipy's dilation"
    print(f"C-space, 8 headings, {grid.width}x{grid.height}: {ours_ms:.2f} ms median "
          f"(scipy.ndimage reference {ref_ms:.2f} ms, ratio {ours_ms / ref_ms:.2f}); rasters included")

    ours_ms, ours = median_ms(lambda: offset_table(plane, plane, d), args.repeat)
    ref_ms, ref = median_ms(lambda: scipy_offsets(plane, d), args.repeat)
    assert np.array_equal(ours, ref), "offset masks differ from the convolution reference"
    print(f"offset masks, 64 heading pairs: {ours_ms:.2f} ms median "
          f"(scipy.signal reference {ref_ms:.2f} ms, ratio {ours_ms / ref_ms:.2f}); rasters included")

    rasters_ms, _ = median_ms(lambda: [plane.cells(h, d) for h in range(8)] + [plane.cells(h, 0.0) for h in range(8)], args.repeat)
    print(f"of which the 16 rasters (shapely distances): {rasters_ms:.2f} ms median")


if __name__ == "__main__":
    main()
