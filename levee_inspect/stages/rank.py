"""rank (flight): per region, Avg = mean LiDAR intensity inside the dilated mask with voids
as zero (paper 3.4), the void fraction, area in m2, the temperature contrast to a ring
around the region and its mean temperature; sorted by the configured rule (paper:
ascending Avg), with optional cuts. A region the LiDAR saw dry can be dropped (dry_ratio,
dry_min_area_m2); with core_pct the thermal evidence reads each region's core temperature, not its
mean. Both are set per segment weights (the defaults suit the v2 weights' whole-seep masks;
configs/dnanet_v1.yaml restores the v1 weights' settings; imaging/ranking.py, docs/dnanet.md)."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Literal

import numpy as np
from pydantic import Field

from levee_inspect.config import StageConfig
from levee_inspect.io.artifacts import align as align_art
from levee_inspect.io.artifacts import dilate as dilate_art
from levee_inspect.io.artifacts import enhance as enhance_art
from levee_inspect.io.artifacts import rank as rank_art
from levee_inspect.pipeline import FlightStage


class RankConfig(StageConfig):
    rule: Literal["paper", "evidence"] = Field("evidence", description="paper: ascending Avg; evidence: water x cold")
    polarity: Literal["auto", "cold", "warm", "both"] = Field(
        "auto", description="hazard water colder (summer) or warmer (winter), auto: the polarity stage's decision, "
                            "both: either sign counts")
    avg_cut: float | None = Field(None, ge=0, le=255, description="keep regions with Avg below this (paper: 10)")
    min_score: float | None = Field(0.4, description="evidence rule: keep regions scoring at least this")
    min_area_m2: float = Field(0.01, ge=0)
    urgency_avg: float = Field(10.0, ge=0, le=255, description="Avg below this is 'wet' (paper's 10)")
    ring_inner_px: int = Field(3, ge=0)
    ring_width_px: int = Field(6, ge=1)
    delta_t_ref_c: float = Field(3.0, gt=0, description="contrast to the flight cool ground that counts as fully cold")
    min_coverage: float = Field(0.3, ge=0, le=1, description="regions with less LiDAR coverage are kept unranked-low")
    core_pct: float | None = Field(
        10.0, ge=0, le=50, description="null: the thermal evidence reads the region's mean temperature (masks that are "
                                       "cold cores already, the v1 weights); a number: its core temperature, this "
                                       "percentile of its temperatures (cold; warm: 100 minus it), for masks that "
                                       "cover a seep out to its wet margin (the v2 weights, the default; the v1 weights: null, "
                                       "configs/dnanet_v1.yaml)")
    dry_ratio: float | None = Field(
        0.85, gt=0, description="drop a region whose mean LiDAR intensity is at least this fraction of its ring's "
                                "when the LiDAR resolves it (dry); for masks whose ring lies outside the object (the v2 "
                                "weights, the default); null: off (configs/dnanet_v1.yaml: with the v1 weights 1.0 "
                                "raised precision but dropped hazards, docs/dnanet.md)")
    dry_min_area_m2: float = Field(
        0.25, ge=0, description="the dry judgement needs a LiDAR sample over at least this much ground (1.6 cells "
                                "of a 0.39 m LiDAR grid); smaller regions keep the benefit of the doubt")
    warm_reference: Literal["p90", "median"] = Field(
        "median", description="polarity warm (winter): the flight's frozen-ground reference for the thermal evidence, "
                           "the median over frames of each frame's median (the frozen ground itself) or of its "
                           "90th percentile (p90: what frozen ground gets up to; configs/dnanet_v1.yaml)")
    unresolved_min_contrast_c: float | None = Field(
        1.0, ge=0, description="on a LiDAR flight, a region too small or too narrow for the LiDAR to judge "
                                "(dry_min_area_m2, dry_min_width_m) needs at least this contrast to its ring in the "
                                "hazard's direction (deg C), the only local evidence left for it (on a flight without "
                                "LiDAR: every region); radiometric frames only; null: off (configs/dnanet_v1.yaml)")
    cold_reference: Literal["p10", "median"] = Field(
        "p10", description="polarity cold (summer): the flight's ground reference for the thermal evidence, the median "
                           "over frames of each frame's 10th percentile (p10: what dry ground gets down to) or of its "
                           "median (the ground itself: finds backflow in a ditch that fills the p10, but passes "
                           "more summer false alarms; docs/dnanet.md)")
    dry_min_width_m: float = Field(
        0.5, ge=0, description="the dry judgement needs a region at least this wide (width_m: its thickest point, "
                               "imaging.ranking.measure_region): a trickle narrower than the LiDAR's cells is never judged dry, however "
                               "long (0: off)")
    relative_ref_fraction: float = Field(
        0.25, gt=0, le=2, description="non-radiometric frames (relative values): the contrast that counts as fully "
                                      "cold is this fraction of the flight's median 10-90 % spread, not delta_t_ref_c")


class Rank(FlightStage):
    name = "rank"
    version = "3"
    Config = RankConfig
    inputs = ("frames", "enhanced", "dilated", "aligned", "polarity")

    def run(self, inputs, out_dir: Path, ctx):
        from levee_inspect.imaging.ranking import (
            core_temperature,
            flight_reference,
            lacks_local_contrast,
            lidar_dry,
            measure_region,
            score,
            urgency,
        )
        from levee_inspect.io.artifacts import polarity as polarity_art

        c = self.config
        pol = polarity_art.read_decision(inputs["polarity"]) if c.polarity == "auto" else c.polarity
        dil, enh, ali = inputs["dilated"], inputs["enhanced"], inputs["aligned"]
        regions, n_frames_det, n_det_raw = [], 0, 0
        t_ref_c = flight_reference(list(enh.meta.values()), pol, c.warm_reference, c.cold_reference)
        # non-radiometric frames (8-bit AGC, raw counts) carry relative values: no contrast in deg C
        # exists, so the reference contrast is a fraction of the flight's own spread of values
        radiometric = all(m.get("radiometric", True) for m in enh.meta.values())
        dt_ref = c.delta_t_ref_c
        if not radiometric:
            spreads = [m["t_p90_c"] - m["t_p10_c"] for m in enh.meta.values()
                       if m.get("t_p90_c") is not None and m.get("t_p10_c") is not None]
            dt_ref = c.relative_ref_fraction * float(np.median(spreads)) if spreads else c.delta_t_ref_c
            dt_ref = dt_ref if dt_ref > 0 else c.delta_t_ref_c
        for fid in dil.order:
            if fid not in dil.frames or dil.meta[fid].get("n_regions", 0) == 0:
                continue
            if fid not in enh.frames or fid not in ali.frames:
                continue
            raw = dilate_art.read_regions(dil.frames[fid], "raw")
            grown = dilate_art.read_regions(dil.frames[fid], "dilated")
            temp_c = enhance_art.read_temp_c(enh.frames[fid])
            inten, void = align_art.read_lidar_view(ali.frames[fid])
            ameta = align_art.read_align_meta(ali.frames[fid])
            gsd = float(ameta["gsd_m"])
            has_lidar = ameta.get("surface", "lidar") == "lidar"
            n_frames_det += 1
            n_det_raw += len(raw)
            for r0, rg in zip(raw, grown, strict=True):
                ev = measure_region(rg, r0, inten, void, temp_c, gsd, c.ring_inner_px, c.ring_width_px,
                                    10.0 if c.core_pct is None else c.core_pct)
                ev["core_temp_c"] = ev["mean_temp_c"] if c.core_pct is None else core_temperature(ev, pol, t_ref_c)
                ev["flight_delta_t_c"] = ev["core_temp_c"] - t_ref_c
                ev["frame"] = fid
                ev["label"] = r0.label
                ev["gsd_m"] = gsd
                ev["lidar"] = has_lidar  # False: no LiDAR on the flight, the thermal evidence alone
                if not radiometric:
                    ev["units"] = "relative"  # temperatures and contrasts in the frames' own grey levels / counts
                ev["score"] = score(ev, c.rule, pol, dt_ref)
                regions.append(ev)
        kept, dropped = [], {}
        for ev in regions:
            why = None
            if ev["area_m2"] < c.min_area_m2:
                why = "area"
            elif ev["lidar"] and ev["lidar_coverage"] < c.min_coverage:
                why = "no LiDAR coverage"
            elif c.dry_ratio is not None and lidar_dry(ev, c.dry_ratio, c.dry_min_area_m2, c.dry_min_width_m):
                why = "dry at LiDAR"
            elif c.unresolved_min_contrast_c is not None and radiometric and lacks_local_contrast(
                    ev, pol, c.unresolved_min_contrast_c, c.dry_min_area_m2, c.dry_min_width_m):
                why = "no local contrast"
            elif c.avg_cut is not None and not (math.isfinite(ev["avg_intensity"]) and ev["avg_intensity"] < c.avg_cut):
                why = "avg_cut"
            elif c.rule == "evidence" and c.min_score is not None and ev["score"] < c.min_score:
                why = "min_score"
            ev["dropped"] = why  # in all_regions.json: locate weighs the views dropped as dry against an area
            if why:
                dropped[why] = dropped.get(why, 0) + 1
                continue
            ev["urgency"] = urgency(ev["score"], ev, c.rule, c.urgency_avg)
            kept.append(ev)
        kept.sort(key=lambda e: (-e["score"], e["frame"], e["label"]))
        rank_art.write_ranked(out_dir, kept, regions)
        return {"summary": f"{len(kept)} of {len(regions)} regions kept ({dropped or 'none dropped'})",
                "run_json": {"rank": {"regions": len(regions), "kept": len(kept), "dropped": dropped, "t_ref_c": t_ref_c,
                                      "polarity": pol,
                                      "frames_with_detections": n_frames_det, "detections": n_det_raw,
                                      "units": "deg C" if radiometric else "relative", "contrast_ref": dt_ref,
                                      "evidence": "thermal and LiDAR" if all(e["lidar"] for e in regions)
                                      else "thermal only (no LiDAR on this flight)"}}}
