"""`levee-inspect run-batch FLIGHT_DIR... -c CONFIG [--executor serial|process|dask]`: several
flights. serial: one after the other, in this process. process / dask: one pool (or cluster)
for the batch; each flight runs in a thread here (its flight-level stages too) and sends its
frame tasks to the shared workers, so the load is balanced frame by frame across flights, not
flight by flight (3 flights on 2 workers would otherwise leave one idle for a third of the
time). With --executor dask a LocalCluster is started, or --scheduler ADDR joins an existing
cluster (its workers must see the same paths: flights, configs, cache)."""

from __future__ import annotations

import json
import os
import time
from pathlib import Path

import click

from levee_inspect.commands._common import DEFAULT_PIPELINE


@click.command("run-batch")
@click.argument("flights", nargs=-1, required=True, type=click.Path(exists=True, file_okay=False))
@click.option("-c", "--config", "configs", multiple=True, type=click.Path(dir_okay=False, exists=True))
@click.option("--pipeline", default=DEFAULT_PIPELINE, show_default=True)
@click.option("--set", "sets", multiple=True, metavar="STAGE.KEY=VALUE")
@click.option("--out", "out_root", type=click.Path(file_okay=False), default="out/batch", show_default=True,
              help="One sub-folder per flight.")
@click.option("--executor", type=click.Choice(["serial", "process", "dask"]), default="serial", show_default=True)
@click.option("--workers", type=click.IntRange(min=1), default=None)
@click.option("--scheduler", default=None, help="Address of an existing Dask scheduler.")
@click.option("--cache-dir", type=click.Path(file_okay=False), default=None)
@click.option("--json", "as_json", is_flag=True, help="Last line: one JSON object with the timings.")
def command(flights, configs, pipeline, sets, out_root, executor, workers, scheduler, cache_dir, as_json):
    """Run the pipeline over several flight folders."""
    from levee_inspect.cache import default_cache_dir
    from levee_inspect.config import resolve_config
    from levee_inspect.executors import make_executor
    from levee_inspect.pipeline import load_pipeline, resolve_pipeline_path
    pipe_path = resolve_pipeline_path(pipeline)
    pipe = load_pipeline(pipe_path)
    resolve_config(pipe.config_classes(), list(configs), list(sets), pipeline_name=pipe.name)  # fail early
    names = [Path(f).resolve().name for f in flights]
    if len(set(names)) != len(names):
        from levee_inspect.errors import ConfigError

        raise ConfigError("two flights share a folder name; their outputs would collide under --out")
    cache = str(Path(cache_dir).resolve()) if cache_dir else str(default_cache_dir())
    n_workers = workers or (os.cpu_count() or 1)
    tasks = [{"pipeline": str(Path(pipe_path).resolve()), "configs": [str(Path(c).resolve()) for c in configs],
              "sets": list(sets), "flight": str(Path(f).resolve()), "cache_dir": cache,
              "out_dir": str((Path(out_root) / n).resolve()), "workers": n_workers}
             for f, n in zip(flights, names, strict=True)]
    t0 = time.perf_counter()
    if executor == "serial":
        results = [_one_flight(t, None) for t in tasks]
    else:
        # one pool / cluster for the whole batch; every flight runs in a thread here and sends
        # its frame tasks to it, so the workers stay busy until the last frame of the last flight
        from concurrent.futures import ThreadPoolExecutor

        ex = make_executor(executor, n_workers, scheduler)
        try:
            # at most max(2, workers) flights at a time: their frame tasks keep the workers
            # busy, and a long batch does not hold every flight's LiDAR grids in memory at once
            with ThreadPoolExecutor(max_workers=min(len(tasks), max(2, n_workers))) as flights_pool:
                results = list(flights_pool.map(lambda t: _one_flight(t, ex), tasks))
        finally:
            ex.close()
    results = sorted(results, key=lambda r: r["flight"])
    wall = time.perf_counter() - t0
    failed = [r for r in results if "error" in r]
    for r in results:
        if "error" in r:
            click.echo(f"{Path(r['flight']).name}: FAILED: {r['error']}")
        else:
            click.echo(f"{Path(r['flight']).name}: {r['seconds']:.1f} s, funnel {r['funnel']}, {r['skipped']} skipped "
                       f"-> {r['out_dir']}")
    click.echo(f"batch of {len(results)} flights in {wall:.1f} s ({executor}, workers={workers or 'auto'})"
               + (f"; {len(failed)} failed" if failed else ""))
    if as_json:
        click.echo(json.dumps({"wall_s": wall, "executor": executor, "workers": workers,
                               "flights": [{k: r[k] for k in ("flight", "seconds", "out_dir", "error") if k in r}
                                           for r in results]}))
    if failed:
        from levee_inspect.errors import InputError

        raise InputError(f"{len(failed)} of {len(results)} flights failed: "
                         + "; ".join(f"{Path(r['flight']).name}: {r['error']}" for r in failed)[:600],
                         hint="the other flights' outputs are complete; fix these and rerun the batch "
                              "(finished stages are cache hits)")


def _one_flight(task: dict, executor) -> dict:
    """run_flight_task, with a fatal problem of this flight (a bad input, or an unexpected error)
    reported as its result, in one line, instead of stopping the other flights of the batch."""
    from levee_inspect.errors import LeveeError, describe_unexpected
    from levee_inspect.runner import run_flight_task

    try:
        return run_flight_task(task, executor)
    except LeveeError as exc:
        err = exc.one_line()
    except Exception as exc:  # noqa: BLE001 - one flight's failure must not lose the others
        err = describe_unexpected(exc)
    return {"flight": task["flight"], "out_dir": task["out_dir"], "seconds": 0.0, "error": err}
