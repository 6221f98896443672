"""Scale-out (issue 8): `levee-inspect run-batch` over three simulated flights, serially, on a
Dask LocalCluster with 1 and with 2 workers, and on a local process pool of 2 (each on a fresh
cache), with the outputs compared byte for byte against the serial run's.

    .venv/bin/python benchmarks/bench_scaleout.py [FLIGHT ...]

Default flights: ~/.cache/levee_inspect/eval/{eval_a,eval_c} (made by
`python benchmarks/eval_detection.py`, or `levee-inspect synth configs/scenes/eval_a.yaml --out ...`)
and the embedded sample_data. The last line is JSON: {"flights", "seconds": {serial, dask_1, dask_2,
process_2}, "speedup_2_vs_1", "identical": {dask_1, dask_2, process_2}}.
"""

from __future__ import annotations

import json
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
COMPARED = ("hazards.geojson", "hazards.csv")


def _run(flights: list[Path], work: Path, name: str, extra: list[str]) -> float:
    t0 = time.perf_counter()
    subprocess.run([sys.executable, "-m", "levee_inspect.cli", "run-batch", *map(str, flights),
                    "-c", str(REPO / "configs" / "base.yaml"), "--out", str(work / name),
                    "--cache-dir", str(work / f"cache_{name}"), *extra], check=True, stdout=subprocess.DEVNULL)
    return time.perf_counter() - t0


def _outputs(root: Path) -> dict[str, bytes]:
    return {str(p.relative_to(root)): p.read_bytes() for p in sorted(root.rglob("*")) if p.name in COMPARED}


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    ev = Path.home() / ".cache" / "levee_inspect" / "eval"
    flights = [Path(f) for f in argv] or [ev / "eval_a", ev / "eval_c", REPO / "sample_data"]
    missing = [str(f) for f in flights if not (f / "flight.yaml").is_file()]
    if missing:
        raise SystemExit(f"no flight at {', '.join(missing)}: make them with benchmarks/eval_detection.py")
    work = Path(tempfile.mkdtemp(prefix="li-scaleout-"))
    secs = {"serial": _run(flights, work, "serial", ["--executor", "serial"])}
    for n in (1, 2):
        secs[f"dask_{n}"] = _run(flights, work, f"dask_{n}", ["--executor", "dask", "--workers", str(n)])
    secs["process_2"] = _run(flights, work, "process_2", ["--executor", "process", "--workers", "2"])
    ref = _outputs(work / "serial")
    same = {k: _outputs(work / k) == ref for k in ("dask_1", "dask_2", "process_2")}
    for k, v in secs.items():
        print(f"{k:<8} {v:7.1f} s")
    print(f"speed-up 2 vs 1 dask workers: {secs['dask_1'] / secs['dask_2']:.2f}; outputs identical to serial: {same}")
    shutil.rmtree(work, ignore_errors=True)
    print(json.dumps({"flights": [str(f) for f in flights], "seconds": secs,
                      "speedup_2_vs_1": secs["dask_1"] / secs["dask_2"], "identical": same,
                      "compared_files": len(ref)}))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
