"""align.time_offset: raycast on the tiny flight: the stage stores each frame's ray-cast pixel map, resamples the
RGB crop through it, and on the NUC-delayed frames (long thermal-RGB baselines) it is closer to the truth than
the best-plane homography of pose mode (benchmarks/eval_alignment.py, the truth: a ray per pixel through the
truth DSM with the true poses and boresight)."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

REPO = Path(__file__).resolve().parents[2]


@pytest.fixture(scope="module")
def raycast_run(tmp_path_factory, tiny_flight):
    root = tmp_path_factory.mktemp("raycast")
    out, cache = root / "out", root / "cache"
    r = subprocess.run([sys.executable, "-m", "levee_inspect.cli", "run", str(tiny_flight), "-c",
                        str(REPO / "configs" / "base.yaml"), "--out", str(out), "--cache-dir", str(cache),
                        "--until", "align", "--no-progress", "--set", "align.time_offset=raycast",
                        "--set", "extrinsics.boresight=true"], capture_output=True, text=True, timeout=900)
    assert r.returncode == 0, r.stderr[-3000:]
    return tiny_flight, out, cache


def test_raycast_stores_its_map_and_beats_the_homography_on_nuc_frames(raycast_run, load_benchmark):
    from levee_inspect.io.artifacts.align import read_align_meta, read_pixel_map, read_rgb_crop, rgb_mapper

    flight, out, cache = raycast_run
    rec = json.loads((out / "run.json").read_text())
    n = rec["stages"]["align"]["frames_total"]
    entries = sorted((cache / "objects" / "align").rglob("align.json"))  # this run's cache holds this run alone
    assert n >= 3 and len(entries) == n
    for meta_path in entries:
        d = meta_path.parent
        meta = read_align_meta(d)
        assert meta["frame_model"] == "raycast" and meta["pixel_map"] is True
        pm = read_pixel_map(d)
        corners = np.array([[0.0, 0.0], [639.0, 511.0]])
        assert np.allclose(rgb_mapper(d)(corners), pm.at(corners))
        assert read_rgb_crop(d).shape == (512, 640, 3)
    res = load_benchmark("eval_alignment").evaluate(out, flight, str(cache))
    rc, po = res["modes"]["raycast"], res["modes"]["pose"]
    assert rc["n_nuc"] >= 1
    # the NUC frames' corners carry the relief parallax a plane cannot hold
    assert rc["corners_nuc_median_px"] < po["corners_nuc_median_px"]
    assert rc["corners_nuc_median_px"] < res["modes"]["pos"]["corners_nuc_median_px"]
