"""dilate (frame): conditional dilation (paper 3.4): a region whose bounding box is under
10 px wide or high grows by 5 px; thresholds also in metres through the frame's GSD."""

from __future__ import annotations

from pathlib import Path
from typing import Literal

import numpy as np
from pydantic import Field

from levee_inspect.config import StageConfig
from levee_inspect.pipeline import FrameStage
from levee_inspect.stages.common import read_json


class DilateConfig(StageConfig):
    units: Literal["px", "m"] = "px"
    min_size_px: int = Field(10, ge=1)
    dilate_px: int = Field(5, ge=0)
    min_size_m: float = Field(0.268, gt=0, description="paper: 10 px x 2.68 cm at 30 m")
    dilate_m: float = Field(0.134, ge=0, description="paper: 5 px x 2.68 cm at 30 m")


class Dilate(FrameStage):
    name = "dilate"
    version = "1"
    level = "frame"
    Config = DilateConfig
    inputs = ("masks", "aligned")
    frames_from = "masks"
    code_modules = ("levee_inspect.imaging.dilation",)

    def run_frame(self, frame_id: str, inputs, out_dir: Path) -> dict:
        from levee_inspect.imaging.dilation import conditional_dilate, pack, regions_from_labels, sizes_in_px

        gsd = float(read_json(Path(inputs["aligned"]) / "align.json")["gsd_m"])
        c = self.config
        min_px, dil_px = sizes_in_px(gsd, c.min_size_px, c.dilate_px, c.units, c.min_size_m, c.dilate_m)
        labels = np.load(Path(inputs["masks"]) / "segment.npz")["labels"]
        raw = regions_from_labels(labels)
        grown = conditional_dilate(raw, labels.shape, min_px, dil_px)
        np.savez_compressed(out_dir / "regions.npz", **{f"raw_{k}": v for k, v in pack(raw).items()},
                            **{f"dil_{k}": v for k, v in pack(grown).items()}, shape=np.array(labels.shape))
        return {"n_regions": len(raw), "n_dilated": int(sum(g.dilated for g in grown)), "gsd_m": gsd,
                "min_size_px": min_px, "dilate_px": dil_px}

