"""Bounded memory: reading + rasterizing LiDAR costs one chunk, not the whole flight.

Writes LAS files of 4 M and 8 M points (written chunk by chunk), then in a fresh process reads
and rasterizes each onto a 200 m x 140 m grid at 0.1 m, and compares the peak RSS. Slow (writes
~360 MB to a temp dir): run with `pytest -m slow tests/unit/io/test_ingest_lidar_memory.py`.
"""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest

CHILD = r"""
import json, resource, sys, time
from levee_inspect.io.lidar import iter_lidar_chunks
from levee_inspect.geometry.rasters import rasterize_lidar, fill_sampling_gaps
t0 = time.perf_counter()
r = rasterize_lidar(iter_lidar_chunks([sys.argv[1]], chunk_points=2_000_000),
                    (500000.0, 4000000.0, 500200.0, 4000140.0), 0.1)
fill_sampling_gaps(r.intensity_mean, r.count)
print(json.dumps({"n": r.n_points, "peak_rss_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024,
                  "seconds": time.perf_counter() - t0}))
"""


def _write(path, n, chunk=1_000_000):
    import laspy
    from pyproj import CRS

    hdr = laspy.LasHeader(point_format=6, version="1.4")
    hdr.scales = np.array([0.001, 0.001, 0.001])
    hdr.offsets = np.array([500000.0, 4000000.0, 0.0])
    hdr.add_crs(CRS.from_epsg(32652))
    rng = np.random.default_rng(0)
    with laspy.open(str(path), mode="w", header=hdr) as w:
        for k in range(0, n, chunk):
            m = min(chunk, n - k)
            pts = laspy.ScaleAwarePointRecord.zeros(m, header=hdr)
            pts.x = 500000.0 + rng.uniform(0, 199.9, m)
            pts.y = 4000000.0 + rng.uniform(0, 139.9, m)
            pts.z = rng.uniform(10, 12, m)
            pts.intensity = rng.integers(1, 256, m).astype(np.uint16)
            pts.classification = np.full(m, 2, np.uint8)
            w.write_points(pts)


@pytest.mark.slow
def test_peak_memory_does_not_grow_with_points(tmp_path):
    res = {}
    for n in (4_000_000, 8_000_000):
        p = tmp_path / f"pts_{n}.las"
        _write(p, n)
        out = subprocess.run(
            [sys.executable, "-c", CHILD, str(p)], capture_output=True, text=True, timeout=900
        )
        assert out.returncode == 0, out.stderr
        res[n] = json.loads(out.stdout.strip().splitlines()[-1])
        assert res[n]["n"] == n
        p.unlink()
    print(res)
    # doubling the points adds < 100 MB: memory is set by the chunk and the grid, not by N
    assert res[8_000_000]["peak_rss_mb"] - res[4_000_000]["peak_rss_mb"] < 100
    assert res[8_000_000]["peak_rss_mb"] < 2048
