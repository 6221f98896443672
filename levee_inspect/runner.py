"""Runs a pipeline over one flight: frame tasks on an executor, flight stages (some in a
background thread beside the frame stages that do not need them), publishing into the cache.

Keys and hit state come from levee_inspect.plan (the same computation `status` uses); the
run record and delivery into --out from levee_inspect.record. Frame stages are keyed and
published per frame, so a killed run resumes where it stopped.
"""

from __future__ import annotations

import shutil
import time
import uuid
from dataclasses import dataclass
from pathlib import Path

from levee_inspect.cache import Cache
from levee_inspect.config import ResolvedConfig, canonical_json
from levee_inspect.errors import ConfigError
from levee_inspect.executors import iter_progress, make_executor, run_frame_batch, run_frame_task
from levee_inspect.fingerprint import save_import_memo, set_import_memo
from levee_inspect.io.artifacts import FlightArtifact, FrameSet
from levee_inspect.pipeline import Pipeline
from levee_inspect.plan import SCHEMA, Planner, StagePlan, cached_result, code_fingerprint
from levee_inspect.record import StageReport, build_record, deliver, format_summary, package_versions

__all__ = ["SCHEMA", "FlightArtifact", "FrameSet", "RunSettings", "Runner", "code_fingerprint", "format_summary",
           "package_versions", "run_flight_task"]


@dataclass
class RunSettings:
    """Runtime settings: never part of a cache key."""

    cache_dir: Path
    out_dir: Path | None = None
    executor: str = "serial"
    workers: int | None = None
    scheduler: str | None = None
    device: str = "cpu"
    until: str | None = None
    force: tuple[str, ...] = ()
    progress: bool = True
    debug: bool = False
    fail_at_frame: str | None = None  # test hook: raise inside this frame
    overlap: bool = False  # flight stages in a background thread beside independent frame stages

    def runtime(self) -> dict:
        return {"device": self.device, "debug": self.debug, "fail_at_frame": self.fail_at_frame,
                "workers": self.workers, "executor": self.executor}


class _Background:
    """A flight stage running in a daemon thread (Ctrl-C does not wait for it) once the stages in
    `waits` are done; join() re-raises its exception (or that of a stage it waited for) in the
    calling thread, every time it is called."""

    def __init__(self, fn, sid: str, waits: list[_Background] = ()):
        import threading

        self._exc: BaseException | None = None

        def target():
            try:
                for w in waits:
                    w.join()
                fn(sid)
            except BaseException as exc:  # noqa: BLE001 - handed to join()
                self._exc = exc

        self._thread = threading.Thread(target=target, name=f"stage-{sid}", daemon=True)
        self._thread.start()

    def join(self, raise_error: bool = True) -> None:
        self._thread.join()
        if raise_error and self._exc is not None:
            raise self._exc


class Runner:
    def __init__(self, pipeline: Pipeline, config: ResolvedConfig, flight_dir: str | Path, settings: RunSettings):
        self.pipeline = pipeline
        self.config = config
        self.flight_dir = Path(flight_dir)
        self.settings = settings
        self.cache = Cache(settings.cache_dir)
        set_import_memo(self.cache.import_memo_path)
        self.planner = Planner(pipeline, config, self.flight_dir, self.cache)
        self.artifacts: dict[str, FlightArtifact | FrameSet] = {}
        self.plans: dict[str, StagePlan] = {}
        self.reports: dict[str, StageReport] = {}
        for sid in settings.force:
            if sid not in pipeline.nodes:
                raise ConfigError(f"--force {sid}: no such stage (stages: {', '.join(pipeline.order)})")
        if settings.until and settings.until not in pipeline.nodes:
            raise ConfigError(f"--until {settings.until}: no such stage (stages: {', '.join(pipeline.order)})")

    # --- running -------------------------------------------------------------------------
    def run(self, executor=None) -> dict:
        """Run the stages; executor: a shared executor for the frame tasks (run-batch hands one
        to every flight; it stays open), else one is made here for this run and closed."""
        t_start = time.time()
        own_executor = executor is None
        run_id = time.strftime("%Y%m%dT%H%M%S", time.gmtime(t_start)) + "-" + uuid.uuid4().hex[:6]
        order = self.pipeline.until(self.settings.until) if self.settings.until else list(self.pipeline.order)
        self.cache.sweep_tmp()  # debris of runs that were killed
        self._t0 = time.perf_counter()
        background: dict[str, _Background] = {}
        try:
            for k, sid in enumerate(order):
                node = self.pipeline.nodes[sid]
                waits = [background[d] for d in self._deps(sid) if d in background]
                if node.cls.level == "flight" and self._overlap(sid, order[k + 1:]):
                    # its thread waits for its own inputs: the next frame stage starts now
                    background[sid] = _Background(self._run_flight_stage, sid, waits=waits)
                    continue
                for b in waits:
                    b.join()  # re-raises the stage's error here
                if node.cls.level == "frame":
                    if executor is None:
                        executor = make_executor(self.settings.executor, self.settings.workers, self.settings.scheduler)
                    self._run_frame_stage(sid, executor)
                else:
                    self._run_flight_stage(sid)
            for b in background.values():
                b.join()
        except KeyboardInterrupt:
            background.clear()  # Ctrl-C: do not wait for a background stage (its thread is a daemon)
            raise
        finally:
            for b in background.values():  # an error elsewhere: let running stages finish publishing
                b.join(raise_error=False)
            if executor is not None and own_executor:
                executor.close()
            self.cache.save_memo()
            save_import_memo()
        record = build_record(self, run_id, t_start, order)
        self.cache.record_run(record)
        if self.settings.out_dir is not None:
            deliver(self, order, record, self.settings.out_dir)
        return record

    def _deps(self, sid: str) -> list[str]:
        return [ref for ref in self.pipeline.nodes[sid].inputs.values() if not ref.startswith("$")]

    def _overlap(self, sid: str, rest: list[str]) -> bool:
        """Run flight stage sid in a background thread when the next stage does not need it and
        that is a frame stage (its workers and sid then share the cores instead of one idling):
        the LiDAR rasters beside enhance, the extrinsics (after the rasters) beside segment.
        Outputs do not depend on it; only the stages' wall-clock seconds overlap (run.json gives
        each stage's start)."""
        if not self.settings.overlap or not rest:
            return False
        nxt = rest[0]
        return sid not in self._deps(nxt) and self.pipeline.nodes[nxt].cls.level == "frame"

    def _run_flight_stage(self, sid: str) -> None:
        node = self.pipeline.nodes[sid]
        rep = StageReport(sid=sid, type=node.type, level="flight")
        plan = self.plans[sid] = self.planner.plan(sid, self.artifacts)
        if sid in self.settings.force:  # --force: drop the entry the plan found; the key stays
            self.cache.force_remove(node.cls.name, plan.key)
            plan.manifest = None
        rep.key = plan.key
        t0 = time.perf_counter()
        rep.start_s = t0 - self._t0
        man = plan.manifest
        if man is not None:
            rep.status = "hit"
        else:
            inst = node.cls(self.config.stages[sid])
            inputs = {slot: self.flight_dir if ref.startswith("$") else self.artifacts[ref]
                      for slot, ref in node.inputs.items()}
            tmp = self.cache.new_temp()
            try:
                ctx = dict(self.settings.runtime(), hash_file=self.cache.hash_raw)
                meta = inst.run(inputs, tmp, ctx) or {}
            except BaseException:
                shutil.rmtree(tmp, ignore_errors=True)
                raise
            man = self.cache.publish(node.cls.name, plan.key, tmp, meta)
            rep.status = "miss"
        rep.seconds = time.perf_counter() - t0
        meta = man.get("meta", {})
        rep.skipped = list(meta.get("skipped", []))
        rep.summary = str(meta.get("summary", ""))
        rep.frames_total = len(meta.get("frames", []))
        self.artifacts[sid] = FlightArtifact(path=self.cache.entry_dir(node.cls.name, plan.key), meta=meta,
                                             digest=man["digest"])
        self.reports[sid] = rep

    def _run_frame_stage(self, sid: str, executor) -> None:
        node = self.pipeline.nodes[sid]
        rep = StageReport(sid=sid, type=node.type, level="frame")
        t0 = time.perf_counter()
        rep.start_s = t0 - self._t0
        plan = self.plans[sid] = self.planner.plan(sid, self.artifacts)
        if sid in self.settings.force:
            for fp in plan.frame_plans.values():
                if fp.key:
                    self.cache.force_remove(node.cls.name, fp.key)
                    fp.manifest = None
        config_json = canonical_json(self.config.slice(sid))
        stage_ref = f"{node.cls.__module__}:{node.cls.__qualname__}"
        results: dict[str, dict] = {}
        tasks = []
        for fid in plan.frames:
            fp = plan.frame_plans[fid]
            if fp.skip is not None or fp.manifest is not None:
                results[fid] = cached_result(fp)
                rep.frames_cached += fp.manifest is not None
                continue
            tasks.append({
                "stage": node.cls.name, "stage_ref": stage_ref, "config_json": config_json, "frame": fid,
                "key": fp.key, "inputs": fp.inputs, "cache_root": str(self.cache.root),
                "runtime": self.settings.runtime(),
            })
        bs = max(1, int(getattr(node.cls, "batch_frames", 1)))
        if bs == 1:
            stream = executor.map(run_frame_task, tasks)
        else:
            batches = [tasks[i:i + bs] for i in range(0, len(tasks), bs)]
            stream = (r for batch in executor.map(run_frame_batch, batches) for r in batch)
        for res in iter_progress(stream, len(tasks), desc=sid, enabled=self.settings.progress):
            results[res["frame"]] = res
            rep.frames_computed += 1
        fs = self.planner.frame_set(sid, plan, results)
        rep.skipped = [{"frame": fid, "reason": fs.skipped[fid]} for fid in plan.frames if fid in fs.skipped]
        self.artifacts[sid] = fs
        rep.key = plan.key
        rep.frames_total = len(plan.frames)
        rep.status = "hit" if not tasks else ("partial" if rep.frames_cached else "miss")
        rep.seconds = time.perf_counter() - t0
        self.reports[sid] = rep


def run_flight_task(task: dict, executor=None) -> dict:
    """One flight of a batch. Without executor: serially in whatever process it lands in. With
    a shared executor (run-batch --executor process|dask): this flight's frame tasks go to it
    beside the other flights' (load balanced per frame, not per flight), its flight-level
    stages run here. Returns a small summary."""
    from levee_inspect.config import resolve_config
    from levee_inspect.pipeline import load_pipeline

    pipe = load_pipeline(task["pipeline"])
    cfg = resolve_config(pipe.config_classes(), task["configs"], task["sets"], pipeline_name=pipe.name)
    st = RunSettings(cache_dir=Path(task["cache_dir"]), out_dir=Path(task["out_dir"]),
                     executor="serial" if executor is None else executor.name,
                     workers=1 if executor is None else task.get("workers", 1), device=task.get("device", "cpu"),
                     progress=False, overlap=executor is not None)
    t0 = time.perf_counter()
    rec = Runner(pipe, cfg, task["flight"], st).run(executor=executor)
    return {"flight": task["flight"], "out_dir": task["out_dir"], "seconds": time.perf_counter() - t0,
            "run_id": rec["run_id"], "skipped": len(rec.get("skipped", [])), "funnel": rec.get("funnel")}
