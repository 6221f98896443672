"""Cache keys that cannot go stale: on a scratch copy of the package, its configs and a flight,
change one dependency of each kind and check that exactly the stages it feeds miss, that
`status` names the reason, and that early cutoff keeps everything downstream cached when the
changed stage's output is byte-identical.

Kinds: a transitively imported module (imaging/mutual_info.py reaches the extrinsics stage
only through imaging/calibration -> imaging/matching), a weight file, a rig file, a config
value and an input file of the flight."""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[2]
WEIGHTS = REPO / "levee_inspect" / "models" / "weights" / "dnanet_sim_v2_deep_wd.pt"


@pytest.fixture(scope="module")
def scratch(tmp_path_factory, tiny_flight):
    if not WEIGHTS.is_file():
        pytest.skip("shipped DNA-Net weights missing (make train-dnanet)")
    root = tmp_path_factory.mktemp("keys")
    code = root / "code"
    ignore = shutil.ignore_patterns("__pycache__", "*.pyc")
    for name in ("levee_inspect", "configs", "pipelines"):
        shutil.copytree(REPO / name, code / name, ignore=ignore)
    shutil.copy(REPO / "pyproject.toml", code / "pyproject.toml")
    flight = root / "flight"
    shutil.copytree(tiny_flight, flight)
    ctx = {"code": code, "flight": flight, "cache": root / "cache", "root": root}
    rec = _run(ctx, "first")
    assert all(s["cache"] == "miss" for s in rec["stages"].values())
    return ctx


def _li(ctx, *args):
    env = dict(os.environ, PYTHONPATH=str(ctx["code"]))
    r = subprocess.run([sys.executable, "-m", "levee_inspect.cli", *map(str, args)], capture_output=True, text=True,
                       timeout=900, env=env, cwd=ctx["code"])
    assert r.returncode == 0, r.stderr[-3000:]
    return r.stdout


def _common(ctx, sets=()):
    out = ["-c", ctx["code"] / "configs" / "base.yaml", "--cache-dir", ctx["cache"]]
    for s in sets:
        out += ["--set", s]
    return out


def _run(ctx, name, sets=()) -> dict:
    out = ctx["root"] / f"out_{name}"
    _li(ctx, "run", ctx["flight"], *_common(ctx, sets), "--out", out, "--no-progress")
    return json.loads((out / "run.json").read_text())


def _status(ctx, sets=()) -> dict[str, dict]:
    rows = [json.loads(line) for line in _li(ctx, "status", ctx["flight"], *_common(ctx, sets), "--json").splitlines()
            if line.startswith("{")]
    return {r["stage"]: r for r in rows}


def _own_misses(rows: dict[str, dict]) -> dict[str, str]:
    """Stages whose own key misses (not only because an upstream stage will rerun)."""
    return {sid: r["reason"] for sid, r in rows.items()
            if r["cache"] == "miss" and not r["reason"].startswith("upstream will rerun")}


def _cached(rec: dict) -> dict[str, str]:
    return {sid: s["cache"] for sid, s in rec["stages"].items()}


def _append(path: Path, text: str) -> bytes:
    old = path.read_bytes()
    path.write_bytes(old + text.encode())
    return old


def test_unchanged_everything_hits(scratch):
    assert _own_misses(_status(scratch)) == {}


def test_transitively_imported_module(scratch):
    mod = scratch["code"] / "levee_inspect" / "imaging" / "mutual_info.py"
    old = _append(mod, "\n# a comment that changes no result\n")
    try:
        misses = _own_misses(_status(scratch))
        assert set(misses) == {"extrinsics"}, misses
        assert "code imaging/mutual_info.py changed" in misses["extrinsics"]
        rec = _run(scratch, "module")
        # extrinsics reruns; its output is byte-identical, so everything downstream stays cached
        assert {s for s, c in _cached(rec).items() if c != "hit"} == {"extrinsics"}
    finally:
        mod.write_bytes(old)


def test_library_shared_by_several_stages(scratch):
    """geometry/rasters.py builds the LiDAR rasters and is used by the stages that read them
    (ray casting, ground heights, the overview, the polarity evidence). After a comment there the lidar output is
    byte-identical, yet each stage that imports rasters.py must rerun on its own key: early
    cutoff through lidar must not leave them cached over changed code."""
    mod = scratch["code"] / "levee_inspect" / "geometry" / "rasters.py"
    old = _append(mod, "\n# another comment\n")
    try:
        misses = _own_misses(_status(scratch))
        assert set(misses) == {"lidar"}, misses  # the rest: "upstream will rerun"
        rec = _run(scratch, "rasters")
        reran = {s for s, c in _cached(rec).items() if c != "hit"}
        assert reran == {"lidar", "extrinsics", "polarity", "align", "locate", "ortho", "plume", "export"}, _cached(rec)
    finally:
        mod.write_bytes(old)


def test_weight_file(scratch):
    import torch

    w = scratch["code"] / "levee_inspect" / "models" / "weights" / "dnanet_sim_v2_deep_wd.pt"
    old = w.read_bytes()
    ckpt = torch.load(w, map_location="cpu", weights_only=True)
    ckpt.setdefault("metrics", {})["note"] = "re-saved: same tensors"
    torch.save(ckpt, w)
    try:
        misses = _own_misses(_status(scratch))
        assert set(misses) == {"segment"}, misses
        assert "weights dnanet_sim_v2_deep_wd.pt changed" in misses["segment"]
        rec = _run(scratch, "weights")
        assert rec["stages"]["segment"]["cache"] == "miss"
        assert rec["stages"]["segment"]["frames_computed"] == rec["stages"]["segment"]["frames_total"]
        assert {s for s, c in _cached(rec).items() if c != "hit"} == {"segment"}
    finally:
        w.write_bytes(old)


def test_rig_file(scratch):
    rig = scratch["code"] / "configs" / "rigs" / "aa450_vuepro.yaml"
    old = _append(rig, "\n# calibrated again: same numbers\n")
    try:
        misses = _own_misses(_status(scratch))
        assert set(misses) == {"ingest"}, misses
        assert "rig aa450_vuepro.yaml changed" in misses["ingest"]
        rec = _run(scratch, "rig")
        assert {s for s, c in _cached(rec).items() if c != "hit"} == {"ingest"}
    finally:
        rig.write_bytes(old)


def test_config_value(scratch):
    misses = _own_misses(_status(scratch, sets=["export.title=another title"]))
    assert set(misses) == {"export"}, misses
    assert "config export.title" in misses["export"]


def test_input_file(scratch):
    import tifffile

    frames = sorted((scratch["flight"] / "thermal").glob("*.tif"))
    f = frames[len(frames) // 2]
    old = f.read_bytes()
    img = tifffile.imread(f)
    desc = tifffile.TiffFile(f).pages[0].description
    img[0, 0] += 1
    tifffile.imwrite(f, img, description=desc)
    try:
        misses = _own_misses(_status(scratch))
        assert set(misses) == {"ingest"}, misses
        assert "input flight changed" in misses["ingest"]
        rec = _run(scratch, "input")
        assert rec["stages"]["ingest"]["cache"] == "miss"
        # only the changed frame is enhanced again
        assert rec["stages"]["enhance"]["frames_computed"] == 1
    finally:
        f.write_bytes(old)


def test_moved_flight_folder(scratch):
    """The frame table records where the frames are: a copy of the flight elsewhere reruns
    ingest (named in status) instead of reading through a table that points at the old place."""
    moved = scratch["root"] / "moved_flight"
    shutil.copytree(scratch["flight"], moved)
    ctx = dict(scratch, flight=moved)
    misses = _own_misses(_status(ctx))
    assert set(misses) == {"ingest"}, misses
    assert "flight folder moved" in misses["ingest"]
    shutil.rmtree(scratch["flight"] / "thermal")  # the old place is gone: nothing may read it
    try:
        rec = _run(ctx, "moved")
        assert rec["stages"]["ingest"]["cache"] == "miss"
        assert rec["stages"]["enhance"]["frames_skipped"] == 0
    finally:
        shutil.copytree(moved / "thermal", scratch["flight"] / "thermal")
