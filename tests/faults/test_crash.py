"""Crashes and concurrency: SIGKILL at random (seeded) points of a run, then rerun: it completes,
resumes from the cache and gives outputs identical to an uninterrupted run's. Two runs racing
on one cache both finish, the cache stays valid and a third run is all hits."""

from __future__ import annotations

import json
import os
import random
import signal
import subprocess
import time
from pathlib import Path

import pytest
from faultkit import (
    assert_frames_accounted,
    full_args,
    li_cmd,
    need_weights,
    noseg_args,
    read_run,
    subprocess_env,
)

REPO = Path(__file__).resolve().parents[2]


# --- helpers -----------------------------------------------------------------------------------
def _start(args: list) -> subprocess.Popen:
    return subprocess.Popen(li_cmd(*args), stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            env=subprocess_env(), cwd=REPO, start_new_session=True)


def _finish(p: subprocess.Popen, timeout: float = 240) -> tuple[int, str, str]:
    out, err = p.communicate(timeout=timeout)
    return p.returncode, out, err


def _run(args: list, timeout: float = 240) -> tuple[int, str, str, float]:
    t0 = time.monotonic()
    rc, out, err = _finish(_start(args), timeout)
    return rc, out, err, time.monotonic() - t0


def _n_entries(cache: Path) -> int:
    return len(list((cache / "objects").glob("*/*/*/MANIFEST.json"))) if (cache / "objects").is_dir() else 0


def _kill_at(args: list, cache: Path, target_entries: int, extra_s: float) -> bool:
    """Start a run; once `target_entries` cache entries are published, wait extra_s more and
    SIGKILL its process group. Progress, not wall time, places the kill, so it lands in the
    intended part of the run (a frame stage, a publish, export, delivery) however loaded the
    machine is. True if the run was killed before it finished."""
    p = _start(args)
    t_end = time.monotonic() + 240
    while p.poll() is None and time.monotonic() < t_end and _n_entries(cache) < target_entries:
        time.sleep(0.01)
    deadline = time.monotonic() + extra_s
    while p.poll() is None and time.monotonic() < deadline:
        time.sleep(0.005)
    if p.poll() is not None:
        p.communicate()
        return False
    os.killpg(p.pid, signal.SIGKILL)
    p.communicate()
    return True


def cache_state(cache: Path) -> dict:
    """Per complete entry (stage/key): its content digest. Also asserts the cache is valid:
    every entry directory has its manifest, and each manifest's files exist with their hashes."""
    from levee_inspect.cache import MANIFEST, sha256_file

    state = {}
    for d in sorted((cache / "objects").glob("*/*/*")):
        m = d / MANIFEST
        assert m.is_file(), f"cache entry without manifest: {d}"
        man = json.loads(m.read_text())
        for rel, h in man["files"].items():
            assert sha256_file(d / rel) == h, f"{d}/{rel} does not match its manifest"
        state[f"{d.parents[1].name}/{d.name}"] = man["digest"]
    return state


def used_digests(cache: Path, record: dict) -> dict:
    """stage -> sorted content digests of the entries the run used (what its outputs are made of).
    Content, not keys: keys also carry the code fingerprint, which others may change mid-test."""
    state = cache_state(cache)
    used: dict[str, list[str]] = {}
    for k in record["keys_used"]:
        hits = [sk for sk in state if sk.endswith("/" + k)]
        assert len(hits) == 1, f"entry {k} used by the run is not in the cache"
        stage = hits[0].split("/")[0]
        used.setdefault(stage, []).append(state[hits[0]])
    assert used
    return {s: sorted(v) for s, v in sorted(used.items())}


def _reused(record: dict) -> bool:
    return any(s["cache"] in ("hit", "partial") or s["frames_cached"] for s in record["stages"].values())


DELIVERED = ("hazards.geojson", "hazards.csv")


def _kill_resume(tmp_path: Path, flight: Path, make_args, base: dict, n_kills: int, seed: int,
                 chain: bool = False) -> list[dict]:
    """n_kills SIGKILLs at seeded random points, each followed by a rerun that must complete with
    outputs identical to the uninterrupted run `base`. Independent (default): each kill on its own
    fresh cache. chain=True: the kills hit successive resumed runs on one cache, then one rerun."""
    rng = random.Random(seed)
    events = []
    n_base = base["n_entries"]
    for i in range(n_kills):
        tag = "chain" if chain else str(i)
        cache, out = tmp_path / f"cache{tag}", tmp_path / f"out{tag}"
        # stratified over the run's cache entries, so kills land in every stage (inside a frame
        # computation, during a publish, in export, during delivery to --out)
        target = min(n_base, int((i + rng.random()) / n_kills * (n_base + 1)))
        if chain:  # every run of the chain must die before it completes
            target = 1 + int((i + rng.random()) / n_kills * max(1, n_base - 2))
        # within 0.1 s of the target entry: a frame of the tiny flight takes ~0.05-0.2 s, so
        # the kill lands inside the next frame computations or publishes, not after the run
        delay = rng.uniform(0.0, 0.1)
        if target >= n_base:
            # after the last entry only delivery and run.json are left: kill right away
            delay = min(delay, 0.01)
        killed = _kill_at(make_args(flight, out, cache), cache, target, delay)
        cache_state(cache) if (cache / "objects").exists() else None  # valid even right after a kill
        events.append({"after_entries": target, "delay_s": round(delay, 2), "killed": killed})
        if chain and i < n_kills - 1:
            continue
        rc, _, err, _ = _run(make_args(flight, out, cache))
        assert rc == 0, (i, delay, err[-2000:])
        assert "Traceback" not in err
        rec = read_run(out)
        assert_frames_accounted(rec, flight)
        ref = base
        if _code(rec) != _code(base["record"]):
            # someone edited a stage's code during the test (shared working tree): compare with an
            # uninterrupted run of the code as it is now
            ref = _baseline(tmp_path / f"rebase{i}", flight, make_args, tuple(base.get("files", {})))
            assert _code(ref["record"]) == _code(rec), "code kept changing during the test"
        assert used_digests(cache, rec) == ref["used"], f"kill {i} ({events[-1]}): outputs differ"
        for name in ref.get("files", {}):
            assert (out / name).read_bytes() == ref["files"][name], f"kill {i}: {name} differs"
        events[-1]["resumed"] = _reused(rec)
    return events


def _code(record: dict) -> dict:
    """stage -> code fingerprint that entered its keys."""
    return {sid: doc.get("code") for sid, doc in record["key_docs"].items()}


def _baseline(tmp_path: Path, flight: Path, make_args, deliver: tuple[str, ...] = ()) -> dict:
    """An uninterrupted run on its own cache: its used entry digests, record and delivered files."""
    cache, out = tmp_path / "cache_base", tmp_path / "out_base"
    rc, _, err, wall = _run(make_args(flight, out, cache))
    assert rc == 0, err[-2000:]
    rec = read_run(out)
    return {"wall_s": wall, "used": used_digests(cache, rec), "record": rec, "n_entries": _n_entries(cache),
            "files": {n: (out / n).read_bytes() for n in deliver}}


# --- kills ---------------------------------------------------------------------------------------
def test_sigkill_then_resume_gives_identical_artefacts_until_align(tmp_path, flight):
    """Without weights: the pipeline up to align; 2 kills (fast variant)."""
    base = _baseline(tmp_path, flight, noseg_args)
    events = _kill_resume(tmp_path, flight, noseg_args, base, n_kills=2, seed=11, chain=True)
    assert all(e["killed"] for e in events), events
    # the killed runs had published entries: the final rerun reuses them
    assert events[-1]["resumed"], events


def _noseg_process(flight, out, cache, *extra, until=None):
    return noseg_args(flight, out, cache, "--executor", "process", "--workers", "2", *extra, until=until)


def test_sigkill_with_overlapped_stages_then_resume_gives_identical_artefacts(tmp_path, flight):
    """Process workers, with the lidar stage in a background thread beside enhance (this
    pipeline runs ingest, lidar, enhance, extrinsics, align): a kill can land while both
    publish; the resumed run gives the serial run's entries."""
    base = _baseline(tmp_path, flight, noseg_args)
    events = _kill_resume(tmp_path, flight, _noseg_process, base, n_kills=2, seed=13, chain=True)
    assert all(e["killed"] for e in events), events
    assert read_run(tmp_path / "outchain")["runtime"]["executor"] == "process"


@pytest.mark.slow
def test_sigkill_ten_points_until_align(tmp_path, flight):
    base = _baseline(tmp_path, flight, noseg_args)
    events = _kill_resume(tmp_path, flight, noseg_args, base, n_kills=10, seed=12)
    assert sum(e["killed"] for e in events) >= 8, events
    assert sum(e["killed"] and e["resumed"] for e in events) >= 6, events


def test_sigkill_then_resume_gives_identical_hazards(tmp_path, flight):
    need_weights()
    base = _baseline(tmp_path, flight, full_args, DELIVERED)
    events = _kill_resume(tmp_path, flight, full_args, base, n_kills=3, seed=21, chain=True)
    assert all(e["killed"] for e in events), events
    assert events[-1]["resumed"], events


@pytest.mark.slow
def test_sigkill_ten_points_full_pipeline(tmp_path, flight):
    need_weights()
    base = _baseline(tmp_path, flight, full_args, DELIVERED)
    events = _kill_resume(tmp_path, flight, full_args, base, n_kills=10, seed=22)
    assert sum(e["killed"] for e in events) >= 8, events


def test_resume_after_kill_inside_a_frame_stage_skips_done_frames(tmp_path, flight):
    """A kill inside align (the slowest frame stage) keeps the frames already published: the
    rerun computes only the others (per-frame resume)."""
    cache, out = tmp_path / "cache", tmp_path / "out"
    rc, _, err, _ = _run(noseg_args(flight, out, cache, until="extrinsics"))
    assert rc == 0, err
    align_dir = cache / "objects" / "align"
    p = _start(noseg_args(flight, out, cache))
    t_end = time.monotonic() + 120
    while time.monotonic() < t_end and p.poll() is None:
        if len(list(align_dir.glob("*/*/MANIFEST.json"))) >= 2:
            break
        time.sleep(0.02)
    if p.poll() is None:
        os.killpg(p.pid, signal.SIGKILL)
    p.communicate()
    done = len(list(align_dir.glob("*/*/MANIFEST.json")))
    assert 2 <= done < 5, f"kill came too late or too early ({done} align frames published)"
    rc, _, err, _ = _run(noseg_args(flight, out, cache))
    assert rc == 0, err
    st = read_run(out)["stages"]["align"]
    assert st["cache"] == "partial" and st["frames_cached"] == done and st["frames_computed"] == 5 - done, st
    cache_state(cache)


def test_damaged_manifest_is_recomputed_not_trusted(cli, tmp_path, flight):
    """A cache entry whose manifest is unreadable (a disk that filled up, a crash of the
    filesystem) is debris: the rerun recomputes that entry only, with the same content."""
    cache, out = tmp_path / "cache", tmp_path / "out"
    assert cli(*noseg_args(flight, out, cache)).code == 0
    before = used_digests(cache, read_run(out))
    victim = sorted((cache / "objects" / "align").glob("*/*/MANIFEST.json"))[0]
    victim.write_text(victim.read_text()[:40])
    res = cli(*noseg_args(flight, out, cache))
    assert res.code == 0, res
    st = read_run(out)["stages"]["align"]
    assert st["frames_computed"] == 1 and st["frames_cached"] == 4, st
    assert used_digests(cache, read_run(out)) == before


# --- concurrency ---------------------------------------------------------------------------------
def _race(tmp_path: Path, flight: Path, make_args, deliver: tuple[str, ...]) -> None:
    cache = tmp_path / "shared_cache"
    outs = [tmp_path / "race_a", tmp_path / "race_b"]
    procs = [_start(make_args(flight, o, cache)) for o in outs]
    results = [_finish(p) for p in procs]
    for rc, _, err in results:
        assert rc == 0, err[-2000:]
        assert "Traceback" not in err
    recs = [read_run(o) for o in outs]
    cache_state(cache)  # valid: every entry has its manifest, files match
    assert not [d for d in (cache / "objects").glob("*/*/*") if not (d / "MANIFEST.json").is_file()]
    used = [used_digests(cache, r) for r in recs]
    assert used[0] == used[1]
    for name in deliver:
        assert (outs[0] / name).read_bytes() == (outs[1] / name).read_bytes(), name
    # a third run is all hits
    rc, _, err, _ = _run(make_args(flight, tmp_path / "third", cache))
    assert rc == 0, err
    rec3 = read_run(tmp_path / "third")
    for sid, st in rec3["stages"].items():
        # same key doc as the racing runs -> must be a hit (a key doc differs only if someone
        # edited that stage's code meanwhile: the fingerprint is part of the key)
        if rec3["key_docs"][sid] == recs[0]["key_docs"][sid]:
            assert st["cache"] == "hit" and st["frames_computed"] == 0, (sid, st)
    assert used_digests(cache, rec3) == used[0]


def test_two_concurrent_runs_share_a_cache_until_align(tmp_path, flight):
    _race(tmp_path, flight, noseg_args, ())


@pytest.mark.slow
def test_two_concurrent_runs_share_a_cache_full(tmp_path, flight):
    need_weights()
    _race(tmp_path, flight, full_args, DELIVERED)
