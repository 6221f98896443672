"""Engine behaviour: keys, cache hits, early cutoff, resume, atomic entries, executors."""

from __future__ import annotations

import json
import shutil

import pytest
import stages_fixture as sf

from levee_inspect.cache import MANIFEST
from levee_inspect.config import resolve_config
from levee_inspect.pipeline import build_pipeline
from levee_inspect.runner import Runner, RunSettings


def make_runner(flight, tmp_path, sets=(), executor="serial", workers=1, cache="cache", out="out", registry=None, **kw):
    pipe = build_pipeline(sf.SPEC, registry=registry or sf.REGISTRY)
    cfg = resolve_config(pipe.config_classes(), [], list(sets))
    st = RunSettings(cache_dir=tmp_path / cache, out_dir=tmp_path / out, executor=executor, workers=workers,
                     progress=False, **kw)
    return Runner(pipe, cfg, flight, st)


def keys(rec):
    return {sid: s["key"] for sid, s in rec["stages"].items()}


def test_key_stable_and_second_run_all_hits(flight, tmp_path):
    r1 = make_runner(flight, tmp_path).run()
    r2 = make_runner(flight, tmp_path).run()
    assert keys(r1) == keys(r2)
    assert all(s["cache"] == "miss" for s in r1["stages"].values())
    assert all(s["cache"] == "hit" for s in r2["stages"].values())
    assert (tmp_path / "out" / "report.txt").read_text() == "report: 55.0\n"
    run_json = json.loads((tmp_path / "out" / "run.json").read_text())
    assert run_json["config"]["square"] == {"factor": 1, "offset": 0.0}
    assert run_json["funnel"] == {"frames": 0}


def test_key_changes_with_config_and_early_cutoff(flight, tmp_path):
    r1 = make_runner(flight, tmp_path).run()
    r2 = make_runner(flight, tmp_path, sets=["square.factor=2"]).run()
    assert r2["stages"]["src"]["cache"] == "hit"
    assert r2["stages"]["square"]["cache"] == "miss"
    assert keys(r1)["square"] != keys(r2)["square"]
    # total 110 > 100: clip output is the same as... not yet; use a low clip so both clip to 50
    r3 = make_runner(flight, tmp_path, sets=["clip.max_value=50"]).run()
    r4 = make_runner(flight, tmp_path, sets=["clip.max_value=50", "square.factor=2"]).run()
    assert r4["stages"]["clip"]["cache"] == "miss"  # its input (the total) changed
    # clipped value identical (50) -> report keyed by clip's output digest: a hit (early cutoff)
    assert r4["stages"]["report"]["cache"] == "hit"
    assert keys(r3)["report"] == keys(r4)["report"]


def test_key_changes_with_input_content_and_version(flight, tmp_path):
    r1 = make_runner(flight, tmp_path).run()
    (flight / "numbers.txt").write_text("f0 1\nf1 2\nf2 3\nf3 4\nf4 6\n")
    r2 = make_runner(flight, tmp_path).run()
    assert r2["stages"]["src"]["cache"] == "miss"
    # only the changed frame is recomputed (per-frame digests from the source)
    assert r2["stages"]["square"]["frames_computed"] == 1
    assert r2["stages"]["square"]["frames_cached"] == 4

    reg = dict(sf.REGISTRY, square=f"{sf.__name__}:Square2")
    r3 = make_runner(flight, tmp_path, registry=reg).run()
    assert keys(r3)["square"] != keys(r2)["square"]
    assert r3["stages"]["square"]["cache"] == "miss"
    del r1


def test_runtime_settings_do_not_enter_keys(flight, tmp_path):
    r1 = make_runner(flight, tmp_path).run()
    r2 = make_runner(flight, tmp_path, executor="process", workers=2, out="elsewhere", device="cuda:0").run()
    assert keys(r1) == keys(r2)
    assert all(s["cache"] == "hit" for s in r2["stages"].values())


def test_frame_stage_resumes_after_crash(flight, tmp_path):
    with pytest.raises(RuntimeError, match="injected failure at frame f3"):
        make_runner(flight, tmp_path, fail_at_frame="f3").run()
    r = make_runner(flight, tmp_path).run()
    assert r["stages"]["square"]["frames_cached"] == 3  # f0, f1, f2 survived the crash
    assert r["stages"]["square"]["frames_computed"] == 2
    assert (tmp_path / "out" / "report.txt").read_text() == "report: 55.0\n"


def test_entry_without_manifest_is_ignored_and_rebuilt(flight, tmp_path):
    runner = make_runner(flight, tmp_path)
    runner.run()
    entry = runner.artifacts["square"].frames["f2"]
    (entry / MANIFEST).unlink()
    (entry / "v.txt").write_text("garbage")
    r = make_runner(flight, tmp_path).run()
    assert r["stages"]["square"]["frames_computed"] == 1
    assert (entry / MANIFEST).is_file() and (entry / "v.txt").read_text() == "9.0"
    assert (tmp_path / "out" / "report.txt").read_text() == "report: 55.0\n"


def test_skipped_frames_recorded_with_reason(flight, tmp_path):
    (flight / "numbers.txt").write_text("f0 1\nf1 bad\nf2 3\n")
    r = make_runner(flight, tmp_path).run()
    sq = r["stages"]["square"]
    assert sq["frames_total"] == 3 and sq["frames_skipped"] == 1
    assert "value is not a number" in sq["skipped"][0]["reason"]
    assert any(s["stage"] == "square" and s["frame"] == "f1" for s in r["skipped"])
    # the skip is cached too: a rerun does not retry it
    r2 = make_runner(flight, tmp_path).run()
    assert r2["stages"]["square"]["cache"] == "hit"


@pytest.mark.parametrize("executor", ["process", "dask"])
def test_executors_give_identical_outputs(flight, tmp_path, executor):
    pytest.importorskip("dask.distributed") if executor == "dask" else None
    r_serial = make_runner(flight, tmp_path, cache="c1", out="o1").run()
    r_other = make_runner(flight, tmp_path, cache="c2", out="o2", executor=executor, workers=2).run()
    assert keys(r_serial) == keys(r_other)
    assert (tmp_path / "o1" / "report.txt").read_bytes() == (tmp_path / "o2" / "report.txt").read_bytes()
    a = make_runner(flight, tmp_path, cache="c1", out="o1")
    a.run()
    b = make_runner(flight, tmp_path, cache="c2", out="o2", executor=executor, workers=2)
    b.run()
    va = {f: (p / "v.txt").read_bytes() for f, p in a.artifacts["square"].frames.items()}
    vb = {f: (p / "v.txt").read_bytes() for f, p in b.artifacts["square"].frames.items()}
    assert va == vb and len(va) == 5


def test_force_recomputes_and_until_stops(flight, tmp_path):
    make_runner(flight, tmp_path).run()
    r = make_runner(flight, tmp_path, force=("sum",)).run()
    assert r["stages"]["sum"]["cache"] == "miss"
    assert r["stages"]["clip"]["cache"] == "hit"  # same output -> early cutoff
    r2 = make_runner(flight, tmp_path, until="square", out="o_until").run()
    assert list(r2["stages"]) == ["src", "square"]


def test_force_plans_each_stage_once_and_recomputes_every_frame(flight, tmp_path, monkeypatch):
    from collections import Counter

    from levee_inspect.plan import Planner

    make_runner(flight, tmp_path).run()
    calls = Counter()
    orig = Planner.plan

    def counting(self, sid, artifacts):
        calls[sid] += 1
        return orig(self, sid, artifacts)

    monkeypatch.setattr(Planner, "plan", counting)
    r = make_runner(flight, tmp_path, force=("square", "sum")).run()
    assert r["stages"]["square"]["cache"] == "miss" and r["stages"]["square"]["frames_computed"] == 5
    assert r["stages"]["sum"]["cache"] == "miss"
    assert calls["square"] == 1 and calls["sum"] == 1, calls


def test_concurrent_publish_keeps_cache_valid(flight, tmp_path):
    import threading

    errors = []

    def go(i):
        try:
            make_runner(flight, tmp_path, out=f"o{i}").run()
        except Exception as e:  # noqa: BLE001
            errors.append(e)

    ts = [threading.Thread(target=go, args=(i,)) for i in range(3)]
    for t in ts:
        t.start()
    for t in ts:
        t.join()
    assert not errors
    outs = {(tmp_path / f"o{i}" / "report.txt").read_text() for i in range(3)}
    assert outs == {"report: 55.0\n"}
    r = make_runner(flight, tmp_path).run()
    assert all(s["cache"] == "hit" for s in r["stages"].values())
    # no debris left in tmp/
    assert not [p for p in (tmp_path / "cache" / "tmp").iterdir() if not p.name.startswith("trash")]


def test_truth_folder_never_enters_the_flight_digest(flight, tmp_path):
    r1 = make_runner(flight, tmp_path).run()
    (flight / "truth").mkdir()
    (flight / "truth" / "hazards.geojson").write_text("{}")
    r2 = make_runner(flight, tmp_path).run()
    assert keys(r1) == keys(r2)
    shutil.rmtree(flight / "truth")


@pytest.mark.parametrize("executor", ["serial", "process"])
def test_batched_frame_stage_prefetches_and_matches_unbatched(flight, tmp_path, executor):
    reg = dict(sf.REGISTRY, square=f"{sf.__name__}:BatchSquare")
    r = make_runner(flight, tmp_path, registry=reg, executor=executor, workers=2)
    rec = r.run()
    fs = r.artifacts["square"]
    assert sum(fs.meta[f]["prefetched"] for f in fs.order) == 4  # batches (f0,f1) (f2,f3) prefetched, f4 alone
    assert (tmp_path / "out" / "report.txt").read_text() == "report: 55.0\n"
    assert rec["stages"]["square"]["frames_computed"] == 5


def test_batched_stage_crash_mid_batch_keeps_published_frames(flight, tmp_path):
    reg = dict(sf.REGISTRY, square=f"{sf.__name__}:BatchSquare")
    with pytest.raises(RuntimeError):
        make_runner(flight, tmp_path, registry=reg, fail_at_frame="f3").run()
    r = make_runner(flight, tmp_path, registry=reg).run()
    assert r["stages"]["square"]["frames_cached"] == 3


def test_temp_debris_of_dead_runs_is_swept(flight, tmp_path):
    import subprocess

    p = subprocess.Popen(["true"])
    p.wait()
    dead = tmp_path / "cache" / "tmp" / f"{p.pid}-deadbeef"
    dead.mkdir(parents=True)
    (dead / "half.bin").write_bytes(b"x" * 10)
    mine = tmp_path / "cache" / "tmp" / f"{__import__('os').getpid()}-alive"
    mine.mkdir()
    make_runner(flight, tmp_path).run()
    assert not dead.exists() and mine.exists()


def _dag_runner(flight, tmp_path, sets=(), **kw):
    pipe = build_pipeline(sf.DAG_SPEC, registry=sf.DAG_REGISTRY)
    assert pipe.order == ["src", "slow", "square", "combine"]
    cfg = resolve_config(pipe.config_classes(), [], list(sets))
    st = RunSettings(cache_dir=tmp_path / kw.pop("cache", "cache"), out_dir=tmp_path / kw.pop("out", "out"),
                     progress=False, **kw)
    return Runner(pipe, cfg, flight, st)


def test_flight_stage_overlaps_the_frame_stage_that_does_not_need_it(flight, tmp_path):
    # slow takes 1.5 s: longer than starting a process pool on a loaded CI machine, so "square
    # starts before slow ends" tests the overlap, not the machine's speed
    sets = ["slow.seconds=1.5"]
    r_off = _dag_runner(flight, tmp_path, sets, cache="c1", out="o1", executor="process", workers=2,
                        overlap=False).run()
    r_on = _dag_runner(flight, tmp_path, sets, cache="c2", out="o2", executor="process", workers=2,
                       overlap=True).run()
    assert keys(r_on) == keys(r_off)
    assert (tmp_path / "o1" / "combined.txt").read_bytes() == (tmp_path / "o2" / "combined.txt").read_bytes()
    assert (tmp_path / "o2" / "combined.txt").read_text() == "5 55.0\n"
    on, off = r_on["stages"], r_off["stages"]
    # off: square starts after slow ended; on: square starts while slow is still running
    # run.json rounds start_s and seconds to the ms: allow both roundings
    assert off["square"]["start_s"] >= off["slow"]["start_s"] + off["slow"]["seconds"] - 2e-3
    assert on["square"]["start_s"] < on["slow"]["start_s"] + on["slow"]["seconds"]
    # combine needs slow: it waits for it
    assert on["combine"]["start_s"] >= on["slow"]["start_s"] + on["slow"]["seconds"] - 2e-3


def test_error_in_an_overlapped_stage_reaches_the_caller(flight, tmp_path):
    from levee_inspect.errors import InputError

    run = _dag_runner(flight, tmp_path, sets=["slow.fail=true"], executor="process", workers=2, overlap=True)
    with pytest.raises(InputError, match="slow stage failed on purpose"):
        run.run()
    assert "combine" not in run.reports
    # square ran beside it and was published: a rerun after the fix reuses it
    r = _dag_runner(flight, tmp_path, executor="process", workers=2, overlap=True).run()
    assert r["stages"]["square"]["cache"] == "hit" and r["stages"]["slow"]["cache"] == "miss"


def test_ctrl_c_does_not_wait_for_an_overlapped_stage(flight, tmp_path, monkeypatch):
    import time

    run = _dag_runner(flight, tmp_path, sets=["slow.seconds=5"], executor="process", workers=2, overlap=True)

    def interrupted(*_a, **_k):
        raise KeyboardInterrupt

    monkeypatch.setattr(run, "_run_frame_stage", interrupted)
    t0 = time.perf_counter()
    with pytest.raises(KeyboardInterrupt):
        run.run()
    assert time.perf_counter() - t0 < 4.0  # slow (5 s) is still running in its daemon thread
