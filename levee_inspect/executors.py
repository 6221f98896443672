"""Executors map frame tasks: serial (in process), process (local pool) and dask.

A task is a plain dict (picklable); `run_frame_task` runs one frame of one stage in
whatever process it lands in, publishes its cache entry atomically and returns a small
result dict. Stage instances (and the models they load in setup()) are kept per worker
process, so a model is loaded once per worker, not once per frame.
"""

from __future__ import annotations

import os
import time
import traceback
from collections.abc import Callable, Iterable, Iterator
from pathlib import Path
from typing import Any

from levee_inspect.errors import FrameSkip, LeveeError

_WORKER_STAGES: dict[str, Any] = {}


def _stage_instance(task: dict) -> Any:
    from levee_inspect.pipeline import import_stage

    ident = task["stage_ref"] + "|" + task["config_json"]
    inst = _WORKER_STAGES.get(ident)
    if inst is None:
        cls = import_stage(task["stage_ref"])
        import json

        inst = cls(cls.Config(**json.loads(task["config_json"])))
        inst.setup(task.get("runtime", {}))
        _WORKER_STAGES[ident] = inst
    return inst


def run_frame_task(task: dict) -> dict:
    """Run one frame: compute into a temp dir, publish under its per-frame key."""
    from levee_inspect.cache import Cache

    t0 = time.perf_counter()
    cache = Cache(task["cache_root"])
    hit = cache.lookup(task["stage"], task["key"])
    if hit is not None:  # another worker or a concurrent run published it meanwhile
        return {"frame": task["frame"], "status": hit["status"], "reason": hit.get("reason"),
                "digest": hit["digest"], "seconds": 0.0, "meta": hit.get("meta", {}), "hit": True}
    tmp = cache.new_temp()
    inputs = {k: (Path(v) if isinstance(v, str) else v) for k, v in task["inputs"].items()}
    try:
        inst = _stage_instance(task)
        hook = task.get("runtime", {}).get("fail_at_frame")
        if hook is not None and hook == task["frame"]:
            # test hook: simulate a crash at this frame (runtime setting, never in a key)
            raise RuntimeError(f"injected failure at frame {task['frame']}")
        meta = inst.run_frame(task["frame"], inputs, tmp) or {}
        man = cache.publish(task["stage"], task["key"], tmp, meta)
        status, reason = man["status"], man.get("reason")
    except FrameSkip as exc:
        for p in tmp.iterdir():
            if p.is_file():
                p.unlink()
        man = cache.publish(task["stage"], task["key"], tmp, {}, status="skipped", reason=exc.one_line())
        status, reason, meta = "skipped", exc.one_line(), {}
    except LeveeError:
        raise
    except Exception as exc:  # a bug or an unexpected input: fail the run, keep what is published
        import shutil

        shutil.rmtree(tmp, ignore_errors=True)
        exc.add_note(f"while running stage {task['stage']} on frame {task['frame']}")
        if task.get("runtime", {}).get("debug"):
            traceback.print_exc()
        raise
    return {"frame": task["frame"], "status": status, "reason": reason, "digest": man["digest"],
            "seconds": time.perf_counter() - t0, "meta": man.get("meta", meta), "hit": False}


def run_frame_batch(tasks: list[dict]) -> list[dict]:
    """Run a batch of frames of one stage in one process: the stage may prefetch the whole
    batch first (e.g. one batched network call), then each frame is published on its own, so
    a crash mid-batch still keeps the frames already published."""
    todo = []
    from levee_inspect.cache import Cache

    for t in tasks:
        if Cache(t["cache_root"]).lookup(t["stage"], t["key"]) is None:
            todo.append(t)
    if len(todo) > 1:
        inst = _stage_instance(todo[0])
        try:
            inst.prefetch([(t["frame"], {k: Path(v) for k, v in t["inputs"].items()}) for t in todo])
        except Exception:  # noqa: BLE001 - the per-frame path below reports the problem frame by frame
            inst.drop_prefetch()
    return [run_frame_task(t) for t in tasks]


class Executor:
    name = "base"

    def map(self, fn: Callable[[dict], dict], tasks: list[dict]) -> Iterator[dict]:
        raise RuntimeError("Executor.map must be overridden")

    def close(self) -> None:
        pass


class SerialExecutor(Executor):
    name = "serial"

    def map(self, fn, tasks):
        for t in tasks:
            yield fn(t)


class ProcessExecutor(Executor):
    """A local process pool (spawn: safe with torch/OpenMP threads in the parent)."""

    name = "process"

    def __init__(self, workers: int | None = None):
        import threading

        self.workers = max(1, workers or os.cpu_count() or 1)
        self._pool = None
        self._lock = threading.Lock()  # run-batch: several flights' threads share one pool

    def _get_pool(self):
        with self._lock:
            if self._pool is None:
                import multiprocessing as mp
                from concurrent.futures import ProcessPoolExecutor

                self._pool = ProcessPoolExecutor(max_workers=self.workers, mp_context=mp.get_context("spawn"))
            return self._pool

    def map(self, fn, tasks):
        if not tasks:
            return
        from concurrent.futures import as_completed

        pool = self._get_pool()
        futs = [pool.submit(fn, t) for t in tasks]
        try:
            for f in as_completed(futs):
                yield f.result()
        except BaseException:
            for f in futs:
                f.cancel()
            raise

    def close(self):
        if self._pool is not None:
            self._pool.shutdown(wait=True, cancel_futures=True)
            self._pool = None


class DaskExecutor(Executor):
    """dask.distributed: a LocalCluster by default, or an existing scheduler address."""

    name = "dask"

    def __init__(self, workers: int | None = None, scheduler: str | None = None):
        try:
            from dask.distributed import Client, LocalCluster
        except ImportError as exc:
            from levee_inspect.errors import ConfigError

            raise ConfigError("--executor dask needs the dask extra", hint="pip install 'levee_inspect[dask]'") from exc
        self._cluster = None
        if scheduler:
            self.client = Client(scheduler)
        else:
            self._cluster = LocalCluster(
                n_workers=max(1, workers or os.cpu_count() or 1), threads_per_worker=1,
                processes=True, dashboard_address=None, silence_logs=40,
            )
            self.client = Client(self._cluster)

    def map(self, fn, tasks):
        if not tasks:
            return
        from dask.distributed import as_completed

        futs = self.client.map(fn, tasks, pure=False)
        for f in as_completed(futs):
            yield f.result()

    def close(self):
        self.client.close()
        if self._cluster is not None:
            self._cluster.close()


def make_executor(name: str, workers: int | None = None, scheduler: str | None = None) -> Executor:
    if name == "serial":
        return SerialExecutor()
    if name == "process":
        return ProcessExecutor(workers)
    if name == "dask":
        return DaskExecutor(workers, scheduler)
    from levee_inspect.errors import ConfigError

    raise ConfigError(f"unknown executor {name!r} (allowed: serial, process, dask)")


def iter_progress(it: Iterable, total: int, desc: str, enabled: bool = True) -> Iterator:
    if not enabled:
        yield from it
        return
    from tqdm import tqdm

    yield from tqdm(it, total=total, desc=desc, unit="frame", leave=False, dynamic_ncols=True)
