"""Small stages used by the engine tests (a flight of numbers)."""

from __future__ import annotations

import json
from pathlib import Path

from levee_inspect.config import StageConfig
from levee_inspect.errors import FrameSkip
from levee_inspect.pipeline import FlightStage, FrameStage


class SourceConfig(StageConfig):
    pass


class Source(FlightStage):
    """Reads FLIGHT/numbers.txt: one 'frame_id value' per line."""

    name = "source"
    Config = SourceConfig
    inputs = ("flight",)

    def run(self, inputs, out_dir, ctx):
        rows = {}
        for line in (Path(inputs["flight"]) / "numbers.txt").read_text().split("\n"):
            if line.strip():
                fid, val = line.split()
                rows[fid] = val
        (out_dir / "rows.json").write_text(json.dumps(rows, sort_keys=True))
        return {"frames": sorted(rows), "frame_digests": {f: f"{f}={v}" for f, v in rows.items()}}


class SquareConfig(StageConfig):
    factor: int = 1
    offset: float = 0.0


class Square(FrameStage):
    name = "square"
    Config = SquareConfig
    inputs = ("src",)
    frames_from = "src"

    def run_frame(self, frame_id, inputs, out_dir):
        rows = json.loads((Path(inputs["src"]) / "rows.json").read_text())
        if rows[frame_id] == "bad":
            raise FrameSkip("value is not a number", path=frame_id)
        v = float(rows[frame_id])
        (out_dir / "v.txt").write_text(repr(v * v * self.config.factor + self.config.offset))
        return {"value": v * v * self.config.factor + self.config.offset}


class SumConfig(StageConfig):
    pass


class Sum(FlightStage):
    name = "sum"
    Config = SumConfig
    inputs = ("sq",)

    def run(self, inputs, out_dir, ctx):
        fs = inputs["sq"]
        total = sum(float((p / "v.txt").read_text()) for p in fs.frames.values())
        (out_dir / "total.txt").write_text(repr(total))
        return {"skipped": [{"frame": f, "reason": r} for f, r in fs.skipped.items()]}


class ClipConfig(StageConfig):
    max_value: float = 100.0


class Clip(FlightStage):
    name = "clip"
    Config = ClipConfig
    inputs = ("total",)

    def run(self, inputs, out_dir, ctx):
        t = float((inputs["total"].path / "total.txt").read_text())
        (out_dir / "clipped.txt").write_text(repr(min(t, self.config.max_value)))
        return {}


class ReportConfig(StageConfig):
    title: str = "report"


class Report(FlightStage):
    name = "report"
    Config = ReportConfig
    inputs = ("clipped",)
    deliverables = ("*.txt",)

    def run(self, inputs, out_dir, ctx):
        c = (inputs["clipped"].path / "clipped.txt").read_text()
        (out_dir / "report.txt").write_text(f"{self.config.title}: {c}\n")
        return {"run_json": {"funnel": {"frames": 0}}}


REGISTRY = {
    "source": f"{__name__}:Source",
    "square": f"{__name__}:Square",
    "sum": f"{__name__}:Sum",
    "clip": f"{__name__}:Clip",
    "report": f"{__name__}:Report",
}

SPEC = {
    "name": "numbers",
    "stages": {
        "src": {"type": "source", "inputs": {"flight": "$flight"}},
        "square": {"type": "square", "inputs": {"src": "src"}},
        "sum": {"type": "sum", "inputs": {"sq": "square"}},
        "clip": {"type": "clip", "inputs": {"total": "sum"}},
        "report": {"type": "report", "inputs": {"clipped": "clip"}},
    },
}


class Square2(Square):
    """The same stage after a behaviour change (version bump)."""

    version = "2"


class BatchSquare(Square):
    """Square, with frames handed over in batches of 2 and computed in prefetch()."""

    batch_frames = 2

    def prefetch(self, frames):
        self._pre = {f: float(json.loads((Path(inp["src"]) / "rows.json").read_text())[f]) for f, inp in frames}

    def drop_prefetch(self):
        self._pre = {}

    def run_frame(self, frame_id, inputs, out_dir):
        pre = getattr(self, "_pre", {}).pop(frame_id, None)
        meta = super().run_frame(frame_id, inputs, out_dir)
        return dict(meta, prefetched=pre is not None)


class SlowConfig(StageConfig):
    seconds: float = 0.4
    fail: bool = False


class Slow(FlightStage):
    """A flight stage that takes a while (like the LiDAR rasters) and that square does not need."""

    name = "slow"
    Config = SlowConfig
    inputs = ("src",)

    def run(self, inputs, out_dir, ctx):
        import time

        from levee_inspect.errors import InputError

        time.sleep(self.config.seconds)
        if self.config.fail:
            raise InputError("slow stage failed on purpose", path=inputs["src"].path)
        rows = json.loads((inputs["src"].path / "rows.json").read_text())
        (out_dir / "n.txt").write_text(str(len(rows)))
        return {}


class CombineConfig(StageConfig):
    pass


class Combine(FlightStage):
    name = "combine"
    Config = CombineConfig
    inputs = ("sq", "slow")
    deliverables = ("*.txt",)

    def run(self, inputs, out_dir, ctx):
        fs = inputs["sq"]
        total = sum(float((p / "v.txt").read_text()) for p in fs.frames.values())
        n = (inputs["slow"].path / "n.txt").read_text()
        (out_dir / "combined.txt").write_text(f"{n} {total!r}\n")
        return {}


DAG_REGISTRY = dict(REGISTRY, slow=f"{__name__}:Slow", combine=f"{__name__}:Combine")

DAG_SPEC = {
    "name": "numbers_dag",
    "stages": {
        "src": {"type": "source", "inputs": {"flight": "$flight"}},
        "slow": {"type": "slow", "inputs": {"src": "src"}},
        "square": {"type": "square", "inputs": {"src": "src"}},
        "combine": {"type": "combine", "inputs": {"sq": "square", "slow": "slow"}},
    },
}
