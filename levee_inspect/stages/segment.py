"""segment (frame): DNA-Net (paper 3.4) on the enhanced frame -> probability -> mask ->
eight-connected regions (label, area, bounding box, centroid)."""

from __future__ import annotations

from pathlib import Path
from typing import Literal

import numpy as np
from pydantic import Field, field_validator

from levee_inspect.config import StageConfig
from levee_inspect.errors import ConfigError
from levee_inspect.io.artifacts import enhance as enhance_art
from levee_inspect.io.artifacts import segment as segment_art
from levee_inspect.paths import WEIGHTS_DIR
from levee_inspect.pipeline import FrameStage


class SegmentConfig(StageConfig):
    weights: str = Field("dnanet_sim_v2_deep_wd.pt", description="checkpoint: a file name in levee_inspect/models/weights/ or a path")
    threshold: float = Field(0.5, gt=0, lt=1, description="probability above which a pixel is cold-region")
    min_area_px: int = Field(4, ge=1, description="regions smaller than this are dropped as noise")
    bf16: Literal["auto", "on", "off"] = Field("auto", description="bf16 autocast (auto: when the CPU has it)")

    @field_validator("bf16", mode="before")
    @classmethod
    def _yaml_on_off(cls, v):
        # YAML 1.1 reads a bare on/off as a boolean (in config files and --set alike)
        return {True: "on", False: "off"}.get(v, v) if isinstance(v, bool) else v


class Segment(FrameStage):
    name = "segment"
    version = "1"
    level = "frame"
    Config = SegmentConfig
    inputs = ("enhanced",)
    frames_from = "enhanced"
    batch_frames = 4  # one batched DNA-Net call per 4 frames (SegmentRunner batches them)

    def file_inputs(self, flight_dir: Path) -> dict[str, Path]:
        p = resolve_weights(self.config.weights)
        return {f"weights {p.name}": p}

    def setup(self, ctx) -> None:
        from levee_inspect.models.infer import SegmentRunner

        path = resolve_weights(self.config.weights)
        bf16 = {"auto": "auto", "on": True, "off": False}[self.config.bf16]
        threads = None
        if ctx and ctx.get("executor") in ("process", "dask") and (ctx.get("workers") or 1) > 1:
            threads = 1  # one thread per worker process: the workers share the cores
        self.runner = SegmentRunner(path, device=(ctx or {}).get("device", "cpu"), threads=threads, bf16=bf16)

    def prefetch(self, frames) -> None:
        if not hasattr(self, "runner"):
            self.setup({})
        imgs = [enhance_art.read_enhanced(inp["enhanced"]) for _f, inp in frames]
        self._probs = dict(zip([f for f, _ in frames], self.runner.predict(imgs), strict=True))

    def drop_prefetch(self) -> None:
        self._probs = {}

    def run_frame(self, frame_id: str, inputs, out_dir: Path) -> dict:
        from levee_inspect.imaging.regions import label_regions

        if not hasattr(self, "runner"):
            self.setup({})
        prob = getattr(self, "_probs", {}).pop(frame_id, None)
        if prob is None:
            img = enhance_art.read_enhanced(inputs["enhanced"])
            prob = self.runner.predict([img])[0]
        mask = prob > self.config.threshold
        regions, labels = label_regions(mask)
        keep = [r for r in regions if r.area_px >= self.config.min_area_px]
        lut = np.zeros(len(regions) + 1, dtype=np.int32)
        for i, r in enumerate(keep, start=1):
            lut[r.label] = i
        labels = lut[labels]
        # the mask as export delivers it (masks/<stem>.png) is made here, once per frame, not
        # on every export rerun
        segment_art.write_segmentation(out_dir, labels, prob)
        return {
            "n_regions": len(keep),
            "regions": [{"label": i, "area_px": r.area_px, "bbox": list(r.bbox), "centroid": list(r.centroid)}
                        for i, r in enumerate(keep, start=1)],
        }


def resolve_weights(name: str) -> Path:
    p = Path(name)
    if not p.is_file():
        p = WEIGHTS_DIR / name
    if not p.is_file():
        raise ConfigError(f"segment.weights: checkpoint {name!r} not found",
                          hint="give a path, or train one with `make train-dnanet`")
    return p
