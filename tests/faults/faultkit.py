"""Helpers of the reliability suite (paths, CLI argument lists, subprocess runs, assertions).
A module of its own: every tests/*/ folder has a conftest.py, so `from conftest import` would be
ambiguous once the whole suite is collected."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

HERE = Path(__file__).resolve().parent
REPO = HERE.parents[1]
DATA = HERE / "data"
SCENE = DATA / "tiny_scene.yaml"
NOSEG_PIPE = DATA / "noseg.yaml"
NOSEG_CFG = DATA / "noseg_config.yaml"
BASE_CFG = REPO / "configs" / "base.yaml"
WEIGHTS = REPO / "levee_inspect" / "models" / "weights" / "dnanet_sim_v2_deep_wd.pt"
SHARED = REPO / ".." / "shared" / "datasets"


def _dev_weights() -> str | None:
    """LEVEE_FAULTS_WEIGHTS=PATH: a stand-in checkpoint (e.g. a tiny untrained DNA-Net) that lets a
    developer exercise the full-pipeline fault cases before the shipped weights exist. The fault
    properties (resume, identical outputs, escaping) do not depend on what the model detects."""
    p = os.environ.get("LEVEE_FAULTS_WEIGHTS")
    return p if p and Path(p).is_file() else None


def need_weights() -> None:
    """Skip (with the reason) a test that needs the segment stage while the DNA-Net weights are absent."""
    if not WEIGHTS.is_file() and _dev_weights() is None:
        pytest.skip(f"needs the DNA-Net weights {WEIGHTS.relative_to(REPO)} (trained separately; not present yet)")


class CliResult:
    def __init__(self, code: int, out: str, err: str):
        self.code, self.out, self.err = code, out, err

    def __repr__(self) -> str:  # shown by pytest on a failed assert
        return f"CliResult(code={self.code}, out={self.out[-1500:]!r}, err={self.err[-1500:]!r})"


def noseg_args(flight: Path, out: Path, cache: Path, *extra: str, until: str | None = None) -> list[str]:
    """`run` arguments for the pipeline without segment (needs no weights)."""
    args = ["run", str(flight), "--pipeline", str(NOSEG_PIPE), "-c", str(NOSEG_CFG), "--out", str(out),
            "--cache-dir", str(cache), "--no-progress"]
    if until:
        args += ["--until", until]
    return args + list(extra)


def full_args(flight: Path, out: Path, cache: Path, *extra: str) -> list[str]:
    """`run` arguments for the whole multilevel pipeline (needs the weights)."""
    dev = []
    if not WEIGHTS.is_file() and _dev_weights() is not None:
        # an untrained stand-in scores low everywhere: keep every region so areas reach the outputs
        dev = ["--set", f"segment.weights={_dev_weights()}", "--set", "rank.min_score=0"]
    return ["run", str(flight), "-c", str(BASE_CFG), "--set", "extrinsics.method=sift",
            "--set", "extrinsics.n_pairs=2", "--set", "extrinsics.candidates=3", *dev,
            "--out", str(out), "--cache-dir", str(cache), "--no-progress", *extra]


def subprocess_env() -> dict:
    env = dict(os.environ)
    # bounded threads: the machine is shared, and a killed child must not leave busy pools
    env.update(OMP_NUM_THREADS="1", OPENBLAS_NUM_THREADS="1", MKL_NUM_THREADS="1", PYTHONHASHSEED="0")
    return env


def li_cmd(*args: str | os.PathLike) -> list[str]:
    return [sys.executable, "-m", "levee_inspect.cli", *[str(a) for a in args]]


def run_sub(*args, timeout: float = 180) -> subprocess.CompletedProcess:
    return subprocess.run(li_cmd(*args), capture_output=True, text=True, timeout=timeout, env=subprocess_env(),
                          cwd=REPO)


def read_run(out: Path) -> dict:
    with open(Path(out) / "run.json", encoding="utf-8") as fh:
        return json.load(fh)


def assert_one_line_error(res, code: int, *needles: str) -> str:
    """A fatal error: the exit code, exactly one non-empty stderr line, no traceback, naming what it must."""
    assert res.code == code if hasattr(res, "code") else res.returncode == code, res
    err = res.err if hasattr(res, "err") else res.stderr
    lines = [ln for ln in err.splitlines() if ln.strip()]
    assert len(lines) == 1, f"expected one error line, got:\n{err}"
    assert "Traceback" not in err
    assert lines[0].startswith("error: "), lines[0]
    for n in needles:
        assert n in lines[0], f"{n!r} not in {lines[0]!r}"
    return lines[0]


def assert_frames_accounted(record: dict, flight: Path) -> None:
    """No frame silently dropped: every thermal file on disk is either a frame of ingest or
    skipped by ingest with a reason; every frame stage's frames = computed + cached + skipped."""
    thermal_on_disk = sorted(p.name for p in (flight / "thermal").iterdir() if p.is_file())
    ing = record["stages"]["ingest"]
    th_skips = [s for s in ing["skipped"] if s.get("camera") == "thermal" and Path(s["file"]).name in thermal_on_disk]
    assert all(s.get("reason") for s in ing["skipped"])
    assert ing["frames_total"] + len(th_skips) == len(thermal_on_disk), (ing, thermal_on_disk)
    for sid, st in record["stages"].items():
        if st["level"] != "frame":
            continue
        assert st["frames_total"] == ing["frames_total"], (sid, st)
        frames = [s["frame"] for s in st["skipped"]]
        assert len(frames) == len(set(frames)) == st["frames_skipped"], (sid, st)
        assert all(s.get("reason") for s in st["skipped"])
        # a frame is a task (computed or cached) unless a stage upstream already skipped it
        upstream = [s for s in st["skipped"] if s["reason"].startswith(("skipped upstream", "not produced by"))]
        assert st["frames_computed"] + st["frames_cached"] + len(upstream) == st["frames_total"], (sid, st)
