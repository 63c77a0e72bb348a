"""Benchmark: traversability (plane-fit slope, L = 2) against `gdaldem slope` on 2001 x 2001.

Run: ``python bench/bench_traversability.py``. Both run in this one process, side by side,
alternating, best of ``--repeat``; gdaldem (Debian gdal-bin, Horn's 3x3 method) is timed as
a subprocess on a GeoTIFF of the same map, so its figure includes reading and writing files.
"""

from __future__ import annotations

import argparse
import shutil
import subprocess
import tempfile
import time
from pathlib import Path

import numpy as np

from testbed.scenario.spec import FbmSpec
from testbed.terrain.elevation import ElevationMap
from testbed.terrain.synthesis import fbm_surface
from testbed.terrain.traversability import analyze


def main() -> None:
    """Print a Markdown table."""
    p = argparse.ArgumentParser(description=__doc__)
    p.add_argument("--size", type=int, default=2001)
    p.add_argument("--repeat", type=int, default=5)
    a = p.parse_args()
    n, res = a.size, 0.5
    z = fbm_surface((n, n), res, res, FbmSpec(seed=1, hurst=0.8, relief_m=20.0, cutoff_m=2.0))
    emap = ElevationMap(z, res, res)
    gdaldem = shutil.which("gdaldem")
    ours, theirs = [], []
    with tempfile.TemporaryDirectory() as tmp:
        tif = Path(tmp) / "map.tif"
        if gdaldem:
            import rasterio
            from rasterio.transform import from_origin

            with rasterio.open(tif, "w", driver="GTiff", width=n, height=n, count=1,
                               dtype="float32", crs="EPSG:32633",
                               transform=from_origin(0, n * res, res, res)) as ds:
                ds.write(z[::-1].astype(np.float32), 1)
        for _ in range(a.repeat):
            t0 = time.perf_counter()
            analyze(emap, 2, 3.0)
            ours.append(time.perf_counter() - t0)
            if gdaldem:
                t0 = time.perf_counter()
                subprocess.run([gdaldem, "slope", "-q", str(tif), str(Path(tmp) / "s.tif")],
                               check=True)
                theirs.append(time.perf_counter() - t0)
    cells = n * n
    print(f"| method ({n} x {n}, best of {a.repeat}) | wall [s] | cells/s |")
    print("| --- | --- | --- |")
    print(f"| testbed.traversability.analyze (L = 2, 25-point plane fit) | {min(ours):.3f} | "
          f"{cells / min(ours):.3g} |")
    if theirs:
        print(f"| gdaldem slope (Horn 3x3, incl. GeoTIFF I/O) | {min(theirs):.3f} | "
              f"{cells / min(theirs):.3g} |")
        print(f"\nratio (testbed cells/s / gdaldem cells/s): {min(theirs) / min(ours):.2f}")
    else:
        print("\ngdaldem not found: apt-get install gdal-bin")


if __name__ == "__main__":
    main()
