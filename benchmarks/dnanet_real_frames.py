"""DNA-Net on real thermal frames: false alarms on real clutter, and whether a real plume is found.

    python benchmarks/dnanet_real_frames.py --weights PATH [--json OUT] [--figdir docs/img]

Two public datasets (read through levee_inspect.paths.datasets_dir(); SOURCE.md in each folder):

- devils_river_vuepro: 115 nadir FLIR Vue Pro 640 frames (raw counts, per-pixel bias removed, NOT
  radiometric) over a winter river into which warmer groundwater seeps along the east bank (Abolt et
  al. 2018). Enhanced in warm polarity (warm is bright), as configs/winter.yaml runs it.
- hit_uav_nadir_subset: 61 nadir 8-bit AGC JPEGs (60-130 m, day and night) over campuses, roads and
  parking lots. No seepage at all: every flagged pixel is a false alarm. Run in cold AND warm polarity.

Each frame goes the pipeline's way: levee_inspect.io.thermal.read_thermal (raw counts for the TIFFs,
grey levels for the JPEGs), imaging.enhance.enhance with the enhance stage's defaults (percentile
stretch, EnhanceConfig.low_pct / high_pct), then the checkpoint (weights_io.load_checkpoint,
dnanet.build_from_arch, infer.forward_probs; the checkpoint's normalisation, input_scale included),
then the segment stage's own rule: prob > SegmentConfig.threshold, eight-connected regions
(imaging.regions.label_regions), regions under SegmentConfig.min_area_px dropped.

Devils River classes, per frame, by a stated heuristic in frame space (water_plume_masks; not a
pipeline feature):
  water = fine texture (33 x 33 px mean of |frame - Gaussian(sigma 2 px)|) below 3 counts, opened
          with a 17 px square (0.5 m), closed with a 51 px square, components >= 3 % of the frame.
          The open water, plume included, is smooth at that scale; vegetation, rocks and gravel are not.
  plume = water whose 51 x 51 px (1.5 m) mean exceeds the water's own 20th percentile by 20 counts
          (docs/devils_river.md measures the plume at ~40 counts above the river), opened with 51 px.
  bank  = everything else (vegetation, rocks, gravel, shade).
The plume is documented (docs/devils_river.md) in frames 110337-110501 and 110637: PLUME_FRAMES.
"Plume found" in a frame: at least half of its heuristic plume pixels flagged (the overlap rule).

Prints one JSON line with every figure at the end; --json OUT writes it too. Figures:
<figdir>/dnanet_real_devils.png and <figdir>/dnanet_real_hituav.png.
"""

from __future__ import annotations

import argparse
import hashlib
import importlib.util
import json
import shutil
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]

# Heuristic constants (frame space, Devils River raw counts); see the module doc.
TEX_SIGMA_PX = 2.0
TEX_WIN_PX = 33
TEX_MAX_COUNTS = 3.0
WATER_OPEN_PX = 17
WATER_CLOSE_PX = 51
WATER_MIN_FRAC = 0.03
PLUME_BASE_PCT = 20.0
PLUME_MARGIN_COUNTS = 20.0
PLUME_WIN_PX = 51
PLUME_FOUND_RECALL = 0.5

PLUME_FRAMES = tuple([f"20170209_{t}" for t in (
    "110337", "110339", "110341", "110343", "110345", "110347", "110349", "110351", "110353", "110355",
    "110357", "110359", "110401", "110403", "110405", "110407", "110409", "110411", "110413", "110415",
    "110417", "110419", "110421", "110423", "110425", "110427", "110429", "110431", "110433", "110435",
    "110437", "110439", "110441", "110443", "110445", "110447", "110449", "110451", "110453", "110455",
    "110457", "110459", "110501", "110637")])
DEVILS_FIGURE_STEMS = ("20170209_110337", "20170209_110401", "20170209_110425",
                       "20170209_110449", "20170209_110501", "20170209_110637")
HITUAV_FIGURE_STEMS = ("0_100_90_0_08290", "0_120_90_0_05526", "0_130_90_0_09871",
                       "1_120_90_0_06161", "1_120_90_0_09430", "1_80_90_0_04800")


def _builder():
    """benchmarks/devils_river_flight.py (dataset_dir, compact_png, the fitted lens and height)."""
    spec = importlib.util.spec_from_file_location("devils_river_flight", REPO / "benchmarks" / "devils_river_flight.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def devils_dir() -> Path:
    from levee_inspect.paths import datasets_dir

    return datasets_dir() / "devils_river_vuepro"


def hituav_dir() -> Path:
    from levee_inspect.paths import datasets_dir

    return datasets_dir() / "hit_uav_nadir_subset"


# ----------------------------------------------------------------------------------------------
# the heuristic classes (Devils River, frame space)


def water_plume_masks(counts: np.ndarray) -> tuple[np.ndarray, np.ndarray, dict]:
    """(H, W) raw counts -> (water, plume, info): bool masks by the module doc's heuristic.

    info: water_base (the water's 20th percentile, counts), plume_threshold (counts)."""
    import cv2

    a = np.asarray(counts, dtype=np.float32)
    if a.ndim != 2:
        raise ValueError(f"expected a (H, W) frame, got shape {a.shape}")
    fin = np.isfinite(a)
    if not fin.any():
        z = np.zeros(a.shape, bool)
        return z, z.copy(), {"water_base": None, "plume_threshold": None}
    a = np.where(fin, a, np.float32(np.median(a[fin])))
    tex = cv2.blur(np.abs(a - cv2.GaussianBlur(a, (0, 0), TEX_SIGMA_PX)), (TEX_WIN_PX, TEX_WIN_PX))
    w = ((tex < TEX_MAX_COUNTS) & fin).astype(np.uint8)
    w = cv2.morphologyEx(w, cv2.MORPH_OPEN, np.ones((WATER_OPEN_PX, WATER_OPEN_PX), np.uint8))
    w = cv2.morphologyEx(w, cv2.MORPH_CLOSE, np.ones((WATER_CLOSE_PX, WATER_CLOSE_PX), np.uint8))
    n, lab, st, _ = cv2.connectedComponentsWithStats(w, connectivity=8)
    big = [i for i in range(1, n) if st[i, cv2.CC_STAT_AREA] >= WATER_MIN_FRAC * a.size]
    water = np.isin(lab, big) & fin
    if not water.any():
        return water, np.zeros(a.shape, bool), {"water_base": None, "plume_threshold": None}
    base = float(np.percentile(a[water], PLUME_BASE_PCT))
    thr = base + PLUME_MARGIN_COUNTS
    plume = (water & (cv2.blur(a, (PLUME_WIN_PX, PLUME_WIN_PX)) > thr)).astype(np.uint8)
    plume = cv2.morphologyEx(plume, cv2.MORPH_OPEN, np.ones((PLUME_WIN_PX, PLUME_WIN_PX), np.uint8)).astype(bool)
    return water, plume & water, {"water_base": base, "plume_threshold": thr}


def class_breakdown(flagged: np.ndarray, water: np.ndarray, plume: np.ndarray) -> dict:
    """Flagged pixels split into bank / open_water / plume: counts, share of the flagged pixels,
    rate (flagged / class pixels), and the plume recall."""
    f = np.asarray(flagged, bool)
    plume = np.asarray(plume, bool)
    open_w = np.asarray(water, bool) & ~plume
    bank = ~(open_w | plume)
    classes = {"bank": bank, "open_water": open_w, "plume": plume}
    n_f = int(f.sum())
    out = {"flagged_px": n_f, "px": {}, "flagged": {}, "share": {}, "rate": {}}
    for k, m in classes.items():
        px, fl = int(m.sum()), int((f & m).sum())
        out["px"][k] = px
        out["flagged"][k] = fl
        out["share"][k] = fl / n_f if n_f else None
        out["rate"][k] = fl / px if px else None
    out["plume_recall"] = out["rate"]["plume"]
    return out


# ----------------------------------------------------------------------------------------------
# the pipeline's segmentation on enhanced frames


class Segmenter:
    """The checkpoint, loaded as the brief and the pipeline do, and the segment stage's thresholding."""

    def __init__(self, weights: Path, bf16: str = "auto", batch: int = 4):
        import torch

        from levee_inspect.models.dnanet import build_from_arch
        from levee_inspect.models.infer import cpu_supports_bf16
        from levee_inspect.models.weights_io import load_checkpoint
        from levee_inspect.stages.segment import SegmentConfig

        # a training run rewrites best.pt every few minutes: read a private copy
        with tempfile.TemporaryDirectory() as td:
            tmp = Path(td) / Path(weights).name
            shutil.copyfile(weights, tmp)
            self.sha256 = hashlib.sha256(tmp.read_bytes()).hexdigest()
            ckpt = load_checkpoint(tmp)
        self.model = build_from_arch(ckpt["arch"])
        self.model.load_state_dict(ckpt["state_dict"])
        self.model.eval()
        for p in self.model.parameters():
            p.requires_grad_(False)
        self.model = self.model.to(memory_format=torch.channels_last)
        self.norm = dict(ckpt["normalisation"])
        self.arch = dict(ckpt["arch"])
        self.metrics = dict(ckpt.get("metrics") or {})
        self.epoch = ckpt.get("epoch")
        self.bf16 = cpu_supports_bf16() if bf16 == "auto" else bf16 == "on"
        cfg = SegmentConfig()
        self.threshold = float(cfg.threshold)
        self.min_area_px = int(cfg.min_area_px)
        self.batch = batch

    def probs(self, imgs: list[np.ndarray]) -> list[np.ndarray]:
        from levee_inspect.models.infer import forward_probs

        out = []
        for s in range(0, len(imgs), self.batch):
            out += forward_probs(self.model, imgs[s:s + self.batch], self.norm, self.bf16)
        return out

    def regions(self, prob: np.ndarray) -> tuple[np.ndarray, list]:
        """The segment stage's rule: prob > threshold, eight-connected regions, small ones dropped.
        -> ((H, W) int32 labels of the kept regions (0 = not flagged), kept regions)."""
        from levee_inspect.imaging.regions import label_regions

        regs, labels = label_regions(prob > self.threshold)
        keep = [r for r in regs if r.area_px >= self.min_area_px]
        lut = np.zeros(len(regs) + 1, np.int32)
        for i, r in enumerate(keep, start=1):
            lut[r.label] = i
        return lut[labels], keep


def enhance_frame(values: np.ndarray, polarity: str) -> np.ndarray:
    """The enhance stage with its defaults (method / percentiles from EnhanceConfig) and a polarity."""
    from levee_inspect.imaging.enhance import enhance
    from levee_inspect.stages.enhance import EnhanceConfig

    c = EnhanceConfig()
    return enhance(values, method=c.method, polarity=polarity, low_pct=c.low_pct, high_pct=c.high_pct)


def enhance_water_stretch(counts: np.ndarray, water: np.ndarray) -> np.ndarray:
    """Diagnostic only: warm polarity with the stretch limits (EnhanceConfig percentiles) taken from
    the heuristic water pixels, so the plume gets the grey range the sunlit banks take otherwise."""
    from levee_inspect.imaging.enhance import enhance, percentile_limits
    from levee_inspect.stages.enhance import EnhanceConfig

    if not water.any():
        return enhance_frame(counts, "warm")
    c = EnhanceConfig()
    lo, hi = percentile_limits(np.where(water, counts, np.nan), c.low_pct, c.high_pct)
    return enhance(counts, method="flight", polarity="warm", flight_range_c=(lo, hi))


def _read(path: Path, raw_counts: bool) -> np.ndarray:
    from levee_inspect.io.thermal import read_thermal

    return np.asarray(read_thermal(path, raw_counts=raw_counts).temp_c, dtype=np.float32)


def _summ(xs):
    xs = [x for x in xs if x is not None]
    if not xs:
        return None
    return {"mean": float(np.mean(xs)), "median": float(np.median(xs)), "min": float(np.min(xs)),
            "max": float(np.max(xs))}


# ----------------------------------------------------------------------------------------------
# Devils River


def run_devils(seg: Segmenter, src: Path, gsd_m: float, keep_for_figure=DEVILS_FIGURE_STEMS):
    files = sorted((src / "tiff_bias_removed").glob("*.tiff"))
    if not files:
        raise SystemExit(f"{src / 'tiff_bias_removed'}: no TIFF frames; is ../shared/datasets mounted?")
    frames, keep = [], {}
    tot = {k: {"flagged": 0, "px": 0} for k in ("bank", "open_water", "plume")}
    totp = {k: {"flagged": 0, "px": 0} for k in ("bank", "open_water", "plume")}
    totw = {k: {"flagged": 0, "px": 0} for k in ("bank", "open_water", "plume")}
    for s in range(0, len(files), seg.batch):
        chunk = files[s:s + seg.batch]
        raws = [_read(f, raw_counts=True) for f in chunk]
        wps = [water_plume_masks(a) for a in raws]
        probs = seg.probs([enhance_frame(a, "warm") for a in raws])
        # diagnostic, not the pipeline: the stretch limits taken from the water pixels only
        probs_w = seg.probs([enhance_water_stretch(a, w) for a, (w, _p, _i) in zip(raws, wps, strict=True)])
        for f, a, p, pw, (water, plume, info) in zip(chunk, raws, probs, probs_w, wps, strict=True):
            labels, regs = seg.regions(p)
            flagged = labels > 0
            cb = class_breakdown(flagged, water, plume)
            flagged_w = seg.regions(pw)[0] > 0
            cbw = class_breakdown(flagged_w, water, plume)
            in_doc = f.stem in PLUME_FRAMES
            n_touch = int(np.count_nonzero(np.unique(labels[plume])))
            rec = {
                "stem": f.stem, "documented_plume_frame": in_doc,
                "flagged_frac": float(flagged.mean()), "flagged_m2": float(flagged.sum() * gsd_m ** 2),
                "n_regions": len(regs), "water_frac": float(water.mean()), "plume_frac": float(plume.mean()),
                "flagged_px": cb["flagged"], "share": cb["share"], "rate": cb["rate"],
                "plume_recall": cb["plume_recall"],
                "plume_found": (cb["plume_recall"] or 0.0) >= PLUME_FOUND_RECALL if plume.any() else None,
                "regions_touching_plume": n_touch, "water_base_counts": info["water_base"],
                "prob_mean": {k: (float(p[m].mean()) if m.any() else None) for k, m in
                              (("bank", ~water), ("open_water", water & ~plume), ("plume", plume))},
                "prob_max_plume": float(p[plume].max()) if plume.any() else None,
                "water_stretch": {"rate": cbw["rate"], "share": cbw["share"], "plume_recall": cbw["plume_recall"]},
            }
            frames.append(rec)
            for k in tot:
                tot[k]["flagged"] += cb["flagged"][k]
                tot[k]["px"] += cb["px"][k]
                if in_doc:
                    totp[k]["flagged"] += cb["flagged"][k]
                    totp[k]["px"] += cb["px"][k]
                    totw[k]["flagged"] += cbw["flagged"][k]
                    totw[k]["px"] += cbw["px"][k]
            if f.stem in keep_for_figure:
                keep[f.stem] = (a, flagged, water, plume, flagged_w)

    def agg(sel, t):
        n_fl = sum(v["flagged"] for v in t.values())
        n_px = sum(v["px"] for v in t.values())
        with_plume = [r for r in sel if r["plume_found"] is not None]
        return {
            "n_frames": len(sel),
            "flagged_frac": n_fl / n_px if n_px else None,
            "flagged_m2_per_frame": _summ([r["flagged_m2"] for r in sel]),
            "n_regions_per_frame": _summ([r["n_regions"] for r in sel]),
            "share_of_flagged": {k: (v["flagged"] / n_fl if n_fl else None) for k, v in t.items()},
            "rate": {k: (v["flagged"] / v["px"] if v["px"] else None) for k, v in t.items()},
            "class_frac_of_frames": {k: (v["px"] / n_px if n_px else None) for k, v in t.items()},
            "plume_recall_pooled": t["plume"]["flagged"] / t["plume"]["px"] if t["plume"]["px"] else None,
            "frames_with_heuristic_plume": len(with_plume),
            "frames_plume_found": sum(1 for r in with_plume if r["plume_found"]),
        }

    doc = [r for r in frames if r["documented_plume_frame"]]
    summary = {"all_frames": agg(frames, tot), "documented_plume_frames": agg(doc, totp),
               "documented_plume_frames_water_stretch": {
                   "what": "diagnostic, not the pipeline: warm, stretch limits = 0.5/99.5 % of the heuristic water",
                   "rate": {k: (v["flagged"] / v["px"] if v["px"] else None) for k, v in totw.items()},
                   "share_of_flagged": {k: (v["flagged"] / max(sum(x["flagged"] for x in totw.values()), 1))
                                        for k, v in totw.items()},
                   "frames_plume_found": sum(1 for r in doc if (r["water_stretch"]["plume_recall"] or 0)
                                             >= PLUME_FOUND_RECALL)},
               "plume_prob_mean_documented": _summ([r["prob_mean"]["plume"] for r in doc]),
               "plume_prob_max_documented": _summ([r["prob_max_plume"] for r in doc])}
    return {"summary": summary, "frames": frames}, keep


# ----------------------------------------------------------------------------------------------
# HIT-UAV


def run_hituav(seg: Segmenter, src: Path, keep_for_figure=HITUAV_FIGURE_STEMS):
    files = sorted((src / "images").glob("*.jpg"))
    if not files:
        raise SystemExit(f"{src / 'images'}: no JPEG frames; is ../shared/datasets mounted?")
    frames, keep = [], {}
    for s in range(0, len(files), seg.batch):
        chunk = files[s:s + seg.batch]
        greys = [_read(f, raw_counts=False) for f in chunk]
        by_pol = {pol: seg.probs([enhance_frame(g, pol) for g in greys]) for pol in ("cold", "warm")}
        for i, (f, g) in enumerate(zip(chunk, greys, strict=True)):
            day_night, alt = f.stem.split("_")[:2]
            rec = {"stem": f.stem, "time": "day" if day_night == "0" else "night", "altitude_m": int(alt)}
            masks = {}
            for pol, probs in by_pol.items():
                labels, regs = seg.regions(probs[i])
                flagged = labels > 0
                masks[pol] = flagged
                areas = [r.area_px for r in regs]
                rec[pol] = {"flagged_frac": float(flagged.mean()), "n_regions": len(regs),
                            "region_px_median": float(np.median(areas)) if areas else None,
                            "region_px_max": int(max(areas)) if areas else None}
            frames.append(rec)
            if f.stem in keep_for_figure:
                keep[f.stem] = (g, masks)
    summary = {}
    for pol in ("cold", "warm"):
        for t in ("day", "night", "all"):
            sel = [r for r in frames if t in ("all", r["time"])]
            summary[f"{pol}_{t}"] = {
                "n_frames": len(sel),
                "flagged_frac": float(np.mean([r[pol]["flagged_frac"] for r in sel])),
                "flagged_frac_per_frame": _summ([r[pol]["flagged_frac"] for r in sel]),
                "n_regions_per_frame": _summ([r[pol]["n_regions"] for r in sel]),
                "frames_with_no_region": sum(1 for r in sel if r[pol]["n_regions"] == 0),
            }
    return {"summary": summary, "frames": frames}, keep


# ----------------------------------------------------------------------------------------------
# figures


def _stretch(a: np.ndarray, lo_pct=1.0, hi_pct=99.5) -> np.ndarray:
    lo, hi = np.percentile(a[np.isfinite(a)], [lo_pct, hi_pct])
    return np.clip((a - lo) / max(hi - lo, 1e-6) * 255, 0, 255).astype(np.uint8)


def _outline(vis: np.ndarray, mask: np.ndarray, bgr, thick: int) -> None:
    import cv2

    cnts, _ = cv2.findContours(mask.astype(np.uint8), cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_NONE)
    cv2.drawContours(vis, cnts, -1, bgr, thick)


def _grid(tiles: list[np.ndarray], path: Path, compact) -> Path:
    import cv2

    n = (len(tiles) + 2) // 3
    tiles = tiles + [np.zeros_like(tiles[0])] * (3 * n - len(tiles))
    path.parent.mkdir(parents=True, exist_ok=True)
    cv2.imwrite(str(path), np.vstack([np.hstack(tiles[3 * r:3 * r + 3]) for r in range(n)]))
    return compact(path)


def devils_figure(keep: dict, res: dict, path: Path, compact, water_stretch: bool = False) -> Path:
    """Frames at 1-99.5 %, flagged regions red, heuristic plume orange, heuristic water thin cyan.
    water_stretch: the diagnostic variant's regions instead (stretch limits from the water only)."""
    import cv2

    by = {r["stem"]: r for r in res["frames"]}
    tiles = []
    for st in DEVILS_FIGURE_STEMS:
        if st not in keep:
            continue
        a, flagged, water, plume, flagged_w = keep[st]
        r = by[st]
        if water_stretch:
            flagged = flagged_w
            lab, _ = cv2.connectedComponents(flagged.astype(np.uint8), connectivity=8)
            r = dict(r, flagged_frac=float(flagged.mean()), n_regions=int(lab) - 1,
                     plume_recall=r["water_stretch"]["plume_recall"])
        vis = cv2.cvtColor(_stretch(a), cv2.COLOR_GRAY2BGR)
        _outline(vis, water, (255, 255, 0), 1)
        _outline(vis, plume, (0, 140, 255), 3)
        _outline(vis, flagged, (0, 0, 255), 2)
        rec = r["plume_recall"]
        txt = f"{st[9:]}  flagged {100 * r['flagged_frac']:.1f}%  {r['n_regions']} reg"
        txt2 = f"plume flagged {100 * rec:.0f}%" if rec is not None else "no heuristic plume"
        for k, t in enumerate((txt, txt2)):
            cv2.putText(vis, t, (8, 28 + 28 * k), cv2.FONT_HERSHEY_SIMPLEX, 0.75, (0, 0, 0), 4)
            cv2.putText(vis, t, (8, 28 + 28 * k), cv2.FONT_HERSHEY_SIMPLEX, 0.75, (0, 255, 255), 2)
        tiles.append(cv2.resize(vis, (480, 384), interpolation=cv2.INTER_AREA))
    return _grid(tiles, path, compact)


def hituav_figure(keep: dict, res: dict, path: Path, compact) -> Path:
    """Frames at 1-99.5 %, regions flagged in warm polarity red, in cold polarity blue."""
    import cv2

    by = {r["stem"]: r for r in res["frames"]}
    tiles = []
    for st in HITUAV_FIGURE_STEMS:
        if st not in keep:
            continue
        g, masks = keep[st]
        vis = cv2.cvtColor(_stretch(g), cv2.COLOR_GRAY2BGR)
        _outline(vis, masks["cold"], (255, 80, 0), 2)
        _outline(vis, masks["warm"], (0, 0, 255), 2)
        r = by[st]
        txt = f"{r['time']} {r['altitude_m']} m  {st[-5:]}"
        txt2 = (f"warm {100 * r['warm']['flagged_frac']:.1f}% {r['warm']['n_regions']}  "
                f"cold {100 * r['cold']['flagged_frac']:.1f}% {r['cold']['n_regions']}")
        for k, t in enumerate((txt, txt2)):
            cv2.putText(vis, t, (8, 28 + 28 * k), cv2.FONT_HERSHEY_SIMPLEX, 0.75, (0, 0, 0), 4)
            cv2.putText(vis, t, (8, 28 + 28 * k), cv2.FONT_HERSHEY_SIMPLEX, 0.75, (0, 255, 255), 2)
        tiles.append(cv2.resize(vis, (480, 384), interpolation=cv2.INTER_AREA))
    return _grid(tiles, path, compact)


# ----------------------------------------------------------------------------------------------


def _pct(x, nd=2):
    return "n/a" if x is None else f"{100 * x:.{nd}f} %"


def markdown_tables(out: dict) -> str:
    """The doc's tables (docs/dnanet.md, "Real thermal frames") from the JSON, so a rerun regenerates them."""
    S = out["devils_river"]["summary"]
    lines = [f"Weights `{out['weights']}` (sha256 {out['weights_sha256'][:12]}, epoch {out['checkpoint_epoch']}, "
             f"its validation IoU {_pct(out['checkpoint_metrics'].get('iou'), 1)}), threshold {out['threshold']}, "
             f"min region {out['min_area_px']} px, bf16 {out['bf16']}.", "",
             "**Devils River, warm polarity** (flagged = pixels of the kept regions; rate = flagged / class pixels)", "",
             "| | documented plume frames | all frames |", "|---|---|---|"]
    a, d = S["all_frames"], S["documented_plume_frames"]

    def row(name, f):
        lines.append(f"| {name} | {f(d)} | {f(a)} |")

    row("frames", lambda s: str(s["n_frames"]))
    row("frame area flagged", lambda s: _pct(s["flagged_frac"]))
    row("flagged m² per frame, median (max)", lambda s: f"{s['flagged_m2_per_frame']['median']:.2f} "
        f"({s['flagged_m2_per_frame']['max']:.2f})")
    row("regions per frame, mean (max)", lambda s: f"{s['n_regions_per_frame']['mean']:.1f} "
        f"({s['n_regions_per_frame']['max']:.0f})")
    row("class area: bank / open water / plume", lambda s: " / ".join(
        _pct(s["class_frac_of_frames"][k], 1) for k in ("bank", "open_water", "plume")))
    row("share of the flagged pixels: bank / open water / plume", lambda s: " / ".join(
        _pct(s["share_of_flagged"][k], 1) for k in ("bank", "open_water", "plume")))
    row("rate: bank / open water / plume", lambda s: " / ".join(
        _pct(s["rate"][k], 3) for k in ("bank", "open_water", "plume")))
    row("plume pixels flagged (pooled)", lambda s: _pct(s["plume_recall_pooled"], 3))
    row("frames where the plume is found (>= 50 % of it flagged)",
        lambda s: f"{s['frames_plume_found']} / {s['frames_with_heuristic_plume']}")
    pm, px = S["plume_prob_mean_documented"], S["plume_prob_max_documented"]
    w = S["documented_plume_frames_water_stretch"]
    lines += ["", f"Probability on the plume (documented frames): per-frame mean {pm['median']:.4f} (median over frames), "
              f"per-frame max {px['median']:.4f} (median; highest {px['max']:.3f}).", "",
              "Diagnostic (not the pipeline): the same frames with the stretch limits taken from the water only: rate "
              "bank / open water / plume " + " / ".join(_pct(w["rate"][k], 3) for k in ("bank", "open_water", "plume"))
              + f"; plume found in {w['frames_plume_found']} / {d['n_frames']} frames.", "",
              "Figure frames:", "", "| frame | area flagged | regions | on bank | plume pixels flagged | "
              "plume flagged, water stretch |", "|---|---|---|---|---|---|"]
    by = {r["stem"]: r for r in out["devils_river"]["frames"]}
    for st in DEVILS_FIGURE_STEMS:
        r = by.get(st)
        if r:
            lines.append(f"| {st} | {_pct(r['flagged_frac'])} | {r['n_regions']} | {_pct(r['share']['bank'], 1)} | "
                         f"{_pct(r['plume_recall'], 2)} | {_pct(r['water_stretch']['plume_recall'], 2)} |")
    H = out["hit_uav"]["summary"]
    lines += ["", "**HIT-UAV** (no seepage: everything flagged is a false alarm)", "",
              "| polarity | frames | area flagged (mean) | per frame median (max) | regions per frame mean (max) | "
              "frames with none |", "|---|---|---|---|---|---|"]
    for pol in ("cold", "warm"):
        for t in ("day", "night", "all"):
            h = H[f"{pol}_{t}"]
            lines.append(f"| {pol}, {t} | {h['n_frames']} | {_pct(h['flagged_frac'])} | "
                         f"{_pct(h['flagged_frac_per_frame']['median'])} ({_pct(h['flagged_frac_per_frame']['max'])}) | "
                         f"{h['n_regions_per_frame']['mean']:.1f} ({h['n_regions_per_frame']['max']:.0f}) | "
                         f"{h['frames_with_no_region']} |")
    return "\n".join(lines) + "\n"


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--weights", type=Path, default=None,
                    help="DNA-Net checkpoint (default: the segment stage's, levee_inspect/models/weights/dnanet_sim_v2_objects.pt)")
    ap.add_argument("--json", type=Path, default=None, help="also write the JSON line here")
    ap.add_argument("--figdir", type=Path, default=REPO / "docs" / "img", help="where the two PNGs go")
    ap.add_argument("--no-figures", action="store_true")
    ap.add_argument("--markdown", type=Path, default=None, help="write the doc's tables (markdown) here")
    ap.add_argument("--bf16", choices=("auto", "on", "off"), default="auto", help="as segment.bf16")
    ap.add_argument("--threads", type=int, default=1, help="torch threads (default 1: small frames, shared cores)")
    args = ap.parse_args(argv)

    import torch

    from levee_inspect.models.infer import default_weights_path

    if args.threads:
        torch.set_num_threads(args.threads)
    weights = args.weights or default_weights_path()
    if not Path(weights).is_file():
        print(f"error: {weights}: checkpoint not found; pass --weights PATH", file=sys.stderr)
        return 2
    b = _builder()
    gsd_m = b.HEIGHT_M * b.PIXEL_UM * 1e-6 / (b.FOCAL_MM * 1e-3)
    t0 = time.perf_counter()
    seg = Segmenter(Path(weights), bf16=args.bf16)
    dv, dv_keep = run_devils(seg, devils_dir(), gsd_m)
    t1 = time.perf_counter()
    hu, hu_keep = run_hituav(seg, hituav_dir())
    t2 = time.perf_counter()
    figs = {}
    if not args.no_figures:
        figs["devils"] = str(devils_figure(dv_keep, dv, args.figdir / "dnanet_real_devils.png", b.compact_png))
        figs["devils_water_stretch"] = str(devils_figure(
            dv_keep, dv, args.figdir / "dnanet_real_devils_waterstretch.png", b.compact_png, water_stretch=True))
        figs["hituav"] = str(hituav_figure(hu_keep, hu, args.figdir / "dnanet_real_hituav.png", b.compact_png))
    out = {
        "weights": str(weights), "weights_sha256": seg.sha256, "checkpoint_epoch": seg.epoch,
        "checkpoint_metrics": seg.metrics, "arch": seg.arch, "normalisation": seg.norm, "bf16": seg.bf16,
        "threshold": seg.threshold, "min_area_px": seg.min_area_px,
        "heuristic": {"tex_sigma_px": TEX_SIGMA_PX, "tex_win_px": TEX_WIN_PX, "tex_max_counts": TEX_MAX_COUNTS,
                      "water_open_px": WATER_OPEN_PX, "water_close_px": WATER_CLOSE_PX,
                      "water_min_frac": WATER_MIN_FRAC, "plume_base_pct": PLUME_BASE_PCT,
                      "plume_margin_counts": PLUME_MARGIN_COUNTS, "plume_win_px": PLUME_WIN_PX,
                      "plume_found_recall": PLUME_FOUND_RECALL},
        "devils_gsd_m": gsd_m,
        "devils_river": dv, "hit_uav": hu, "figures": figs,
        "seconds": {"devils": round(t1 - t0, 1), "hit_uav": round(t2 - t1, 1)},
    }
    if args.markdown:
        args.markdown.parent.mkdir(parents=True, exist_ok=True)
        args.markdown.write_text(markdown_tables(out))
    line = json.dumps(out)
    if args.json:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(line + "\n")
    print(line)
    return 0


if __name__ == "__main__":
    sys.exit(main())
