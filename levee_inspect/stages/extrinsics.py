"""extrinsics (flight): the thermal->RGB transform from matched pairs (paper 3.2.2, 4.1):
RGB brought to the thermal GSD (eq. 1), features + ratio test + slope consistency (eq. 2) +
RANSAC per pair, least squares over the inliers of several pairs (paper: 4), sanity checks,
and the baseline delta_t_std of the pairs used. Fallbacks are recorded, down to the rig's
prior (the nominal mounting through the ground plane)."""

from __future__ import annotations

from pathlib import Path
from typing import Literal

import numpy as np
from pydantic import Field

from levee_inspect.config import StageConfig
from levee_inspect.pipeline import FlightStage
from levee_inspect.stages.common import flight_info, read_json, write_json


class ExtrinsicsConfig(StageConfig):
    method: Literal["superpoint", "sift", "orb", "akaze"] = "superpoint"
    model: Literal["homography", "affine", "similarity"] = "homography"
    ratio: float = Field(0.9, gt=0, le=1, description="nearest-neighbour ratio d1/d2 threshold (paper 3.2.2)")
    slope_deg: float = Field(5.0, ge=0, le=90, description="eq. 2 slope-consistency tolerance; 0 = off")
    ransac: Literal["usac_magsac", "usac_default", "usac_accurate", "ransac", "lmeds"] = "usac_magsac"
    thresh_px: float = Field(3.0, gt=0)
    n_pairs: int = Field(4, ge=1, le=64, description="pairs pooled (paper: 4); spread along the flight")
    candidates: int = Field(16, ge=1, description="frames examined for texture when choosing the pairs")
    fallback: tuple[str, ...] = Field(("sift", "mi", "ecc", "prior"),
                                      description="after the network: classical features, mutual information, "
                                                  "ECC, the rig prior (in this order)")
    consensus_px: float = Field(8.0, gt=0, description="drop a pair whose transform is this far (thermal px) "
                                                        "from the median of all pairs")
    mi_search_px: float = Field(25.0, gt=0, description="MI search range around the prior (thermal px)")
    mi_search_deg: float = Field(1.5, ge=0, description="MI rotation search range (deg)")
    dt_tolerance_s: float = Field(0.05, ge=0, description="calibration pairs have |dt - median dt| below this")
    max_prior_dev_px: float = Field(40.0, gt=0, description="reject a pair's transform this far (mean corner "
                                    "distance, thermal px) from the rig's nominal mounting")
    use_rig_extrinsics: bool = Field(False, description="skip matching, use the rig file's H and delta_t_std")


class Extrinsics(FlightStage):
    name = "extrinsics"
    version = "1"
    Config = ExtrinsicsConfig
    inputs = ("frames", "lidar")
    code_modules = ("levee_inspect.imaging.matching", "levee_inspect.geometry.alignment",
                    "levee_inspect.imaging.calibration")

    def run(self, inputs, out_dir: Path, ctx):
        from levee_inspect.imaging.calibration import calibrate_extrinsics

        info = flight_info(inputs["frames"].path)
        rows = read_json(inputs["frames"].path / "frames.json")
        result = calibrate_extrinsics(rows, info, inputs["lidar"].path, self.config)
        write_json(out_dir / "extrinsics.json", result)
        return {"summary": f"{result['method']}: {result['n_inliers']} inliers over {len(result['pairs'])} pairs, "
                           f"delta_t_std {result['delta_t_std_s'] * 1e3:.1f} ms",
                "run_json": {"extrinsics": {k: result[k] for k in ("method", "n_inliers", "delta_t_std_s",
                                                                  "fallbacks", "residual_px", "ok")}}}


def load_extrinsics(path: Path) -> dict:
    return read_json(Path(path) / "extrinsics.json")


def np_h(d: dict) -> np.ndarray:
    return np.asarray(d["H_thermal_to_rgb"], dtype=np.float64)
