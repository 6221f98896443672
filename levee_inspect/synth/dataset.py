"""Training data for DNA-Net and the cross-modal matcher (levee-inspect synth-dataset).

Each sample is a small local patch of levee (70 m of it, land side) seen by one nadir thermal
frame at a random altitude (20-50 m), heading, season and time of day, with random hazards and
every decoy type. Written:
  DIR/images/<id>.tif        uint16 FLIR-style radiometric TIFF (same format as a flight's thermal/)
  DIR/masks/<id>.png         uint8 0/255 segmentation targets (levee_inspect.synth.labels)
  DIR/ignore/<id>.png        uint8 0/255 ignore (left out of loss and metrics)
  DIR/hazard_masks/<id>.png  uint8 0/255 every visible hazard pixel (hazard-only metrics)
  DIR/pairs/thermal/<id>.tif the same thermal frame (hard link when possible)
  DIR/pairs/rgb/<id>.jpg     RGB rendered through the thermal camera itself (thermal GSD,
                             pixel-aligned: identity homography), 640x512
  DIR/split/train.txt, DIR/split/test.txt   ids, ~80/20
  DIR/samples.csv            id, season, polarity, time_of_day, altitude_m, yaw_deg, netd_mk, sim_version,
                             n_hazard_px, n_target_px, n_ignore_px, profile (mixed | winter_decoys)
  DIR/objects.csv            id, object, class, is_hazard, px, contrast_c, label (one row per object seen)
  DIR/README.md              the layout and the target definition
Public API: write_dataset(out_dir, n, seed=0, pairs=True, progress=None, sim_version=2, winter_decoys=0) -> dict
(counts, seconds); render_sample(i, seed, bank, with_rgb, sim_version, profile) ; sample_scene(rng, seed,
sim_version, profile); PROFILES.
"""

from __future__ import annotations

import csv
import os
import time
from pathlib import Path

import cv2
import numpy as np

from levee_inspect.geometry.camera import CameraModel
from levee_inspect.geometry.pose import CameraPose
from levee_inspect.synth.labels import frame_labels
from levee_inspect.synth.noise import NoiseBank
from levee_inspect.synth.scene import SceneConfig
from levee_inspect.synth.sensor import VuePro
from levee_inspect.synth.thermal import annotate_contrasts, make_fpn, render_thermal, write_flir_tiff
from levee_inspect.synth.world import World

THERMAL = CameraModel(width=640, height=512, focal_m=0.019, pixel_size_m=17e-6, cx=319.5, cy=255.5)
PATCH_LEN_M = 70.0


# Where a winter_decoys view is centred across the levee (d, m): the roofs' zone, the road and tree line,
# the land-side slope and crest (levee_inspect.synth.terrain.PROFILE_D, hazards.place_objects).
DECOY_ZONES_D = ((-42.0, -34.0), (-34.0, -22.0), (-14.0, -2.0))
PROFILES = ("mixed", "winter_decoys")


def sample_scene(rng: np.random.Generator, seed: int, sim_version: int = 2,
                 profile: str = "mixed") -> tuple[SceneConfig, dict]:
    """Random scene keys and view for one sample.

    profile "mixed": the training mix (both seasons, 2-6 hazards, 3-8 decoys, 20-50 m).
    profile "winter_decoys": a winter frame without any hazard, low (20-35 m) and centred on a roof, the
    road and tree line or the levee's slope and crest, with 6-12 decoys weighted to roofs and vehicles
    (labelled by the one target definition: a decoy that stands out warm is still a target). In winter the
    hazard polarity is warm, and a frame whose stretch is set by a large cold roof or shadow shows the rest
    of it (a field, the levee's sunlit strip) as one bright surface: these frames teach that extended
    terrain, however bright, is background."""
    if profile == "winter_decoys":
        return _winter_decoys_scene(rng, seed, sim_version)
    if profile != "mixed":
        raise ValueError(f"unknown sample profile {profile!r}: one of {PROFILES}")
    season = "summer" if rng.random() < 0.6 else "winter"
    if season == "summer":
        tod = float(rng.uniform(7.0, 17.0)) if rng.random() < 0.85 else float(rng.uniform(21.0, 23.9))
    else:
        tod = float(rng.uniform(9.0, 15.5))
    n_h = int(rng.integers(2, 7))
    n_d = int(rng.integers(3, 9))
    # every decoy type is likely in every sample; the mix is jittered so counts vary
    dmix = {k: float(rng.uniform(0.5, 1.5)) for k in ("tree", "shadow", "puddle", "metal_roof", "vehicle")}
    hmix = {k: float(rng.uniform(0.3, 1.5)) for k in ("seepage", "piping", "backflow", "leakage")}
    cfg = SceneConfig(seed=seed, season=season, time_of_day=tod, strip_length_m=PATCH_LEN_M, n_hazards=n_h,
                      n_decoys=n_d, decoy_mix=dmix, hazard_mix=hmix, heading_deg=float(rng.uniform(0, 360)),
                      netd_mk=float(rng.uniform(35, 70)), sim_version=sim_version)
    return cfg, _view(rng, (20.0, 50.0), (-40.0, -8.0))


def _view(rng: np.random.Generator, alt_m: tuple[float, float], d_m: tuple[float, float]) -> dict:
    """The camera's view of one sample: altitude and across-levee offset from the given ranges, the rest as
    every profile draws it (the draws keep their order: a profile's frames do not move with this helper)."""
    return {"alt_m": float(rng.uniform(*alt_m)), "a_m": float(rng.uniform(22.0, PATCH_LEN_M - 22.0)),
            "d_m": float(rng.uniform(*d_m)), "yaw_off_deg": float(rng.choice([0.0, 180.0]) + rng.normal(0, 6.0)),
            "roll_deg": float(rng.normal(0, 1.0)), "pitch_deg": float(rng.normal(0, 1.0)),
            "speed_mps": float(rng.uniform(2.0, 5.0))}


def _winter_decoys_scene(rng: np.random.Generator, seed: int, sim_version: int) -> tuple[SceneConfig, dict]:
    tod = float(rng.uniform(9.0, 15.5))
    dmix = {"tree": float(rng.uniform(0.5, 1.5)), "shadow": float(rng.uniform(0.3, 1.0)),
            "puddle": float(rng.uniform(0.3, 1.0)), "metal_roof": float(rng.uniform(1.5, 3.0)),
            "vehicle": float(rng.uniform(0.8, 2.0))}
    cfg = SceneConfig(seed=seed, season="winter", time_of_day=tod, strip_length_m=PATCH_LEN_M, n_hazards=0,
                      n_decoys=int(rng.integers(6, 13)), decoy_mix=dmix, heading_deg=float(rng.uniform(0, 360)),
                      netd_mk=float(rng.uniform(35, 70)), sim_version=sim_version)
    zone = DECOY_ZONES_D[int(rng.integers(0, len(DECOY_ZONES_D)))]
    return cfg, _view(rng, (20.0, 35.0), zone)


def render_sample(i: int, seed: int, bank: NoiseBank, with_rgb: bool = True, sim_version: int = 2,
                  profile: str = "mixed"):
    """One sample: (temp_c (512, 640) float32, hazard mask, target mask, ignore mask, bgr or None, info).

    The masks are uint8 0/255: hazard = every visible hazard pixel (whatever its contrast), target and
    ignore = levee_inspect.synth.labels.frame_labels. info: the samples.csv row, plus "objects" (the
    per-object label records, not a csv column). A profile other than "mixed" draws from its own random
    stream, so that sample i of a profile is not a variant of mixed sample i."""
    rng = np.random.default_rng([seed, i] if profile == "mixed" else [seed, i, PROFILES.index(profile)])
    cfg, view = sample_scene(rng, seed * 1_000_003 + i, sim_version, profile)
    # the bank's textures are shared across samples; a random offset makes each patch different
    bank.offsets = rng.uniform(0, bank.size, size=bank.offsets.shape)
    w = World.build(cfg, a_range=(0.0, PATCH_LEN_M), rng=rng, bank=bank, origin_xy=np.zeros(2), annotate=False,
                    tex_key=seed)
    x, y = w.levee.at(view["a_m"], view["d_m"])
    z = float(w.levee.dtm_z(np.array([x]), np.array([y]))[0]) + view["alt_m"]
    yaw = (w.levee.heading_deg + view["yaw_off_deg"]) % 360.0
    pose = CameraPose.from_pos(np.array([x, y, z]), view["roll_deg"], view["pitch_deg"], yaw)
    half = 0.5 * THERMAL.width * THERMAL.gsd_m(view["alt_m"]) * 1.3 + 3.0
    annotate_contrasts(w, w.objects_in(x - half, y - half, x + half, y + half))
    if cfg.sim_version >= 2:
        fpn = VuePro(rng, (THERMAL.height, THERMAL.width), cfg.netd_mk, cfg.nuc_interval_frames)
        since_nuc = int(rng.integers(0, cfg.nuc_interval_frames))
    else:
        fpn = make_fpn(rng, (THERMAL.height, THERMAL.width), cfg.netd_mk)
        since_nuc = 0
    temp_c, s = render_thermal(w, THERMAL, pose, rng, fpn=fpn, speed_mps=view["speed_mps"], step=2,
                               frame_index=since_nuc)
    haz, _cold = w.visible_masks(s, (THERMAL.height, THERMAL.width))
    target, ignore, records = frame_labels(w, s, temp_c, cfg.netd_mk)
    bgr = None
    if with_rgb:
        from levee_inspect.synth.rgb import render_rgb

        bgr = render_rgb(w, THERMAL, pose, rng, grid_step=2)
    info = {"season": cfg.season, "polarity": "cold" if cfg.season == "summer" else "warm",
            "time_of_day": round(cfg.time_of_day, 3), "altitude_m": round(view["alt_m"], 3),
            "yaw_deg": round(yaw, 3), "netd_mk": round(cfg.netd_mk, 2), "sim_version": cfg.sim_version,
            "n_hazard_px": int((haz > 0).sum()), "n_target_px": int((target > 0).sum()),
            "n_ignore_px": int((ignore > 0).sum()), "profile": profile, "objects": records}
    return temp_c, haz, target, ignore, bgr, info


def dataset_readme(n: int, seed: int, pairs: bool, sim_version: int, winter_decoys: int = 0) -> str:
    from levee_inspect.synth import labels

    cmd = f"levee-inspect synth-dataset --out DIR --n {n} --seed {seed}" + ("" if pairs else " --no-pairs")
    if winter_decoys:
        cmd += f" --winter-decoys {winter_decoys}"
    if sim_version != 2:
        cmd += f" --sim-version {sim_version}"
    return (f"# Simulated thermal segmentation dataset (simulator v{sim_version})\n\n"
            f"Made by `{cmd}`; audit it with `python -m levee_inspect.synth.audit DIR`.\n\n"
            "- images/<id>.tif: uint16 radiometric TIFF, T_C = counts * 0.04 - 273.15 (apparent, emissivity 1)\n"
            "- masks/<id>.png: 0/255 segmentation TARGETS (definition below)\n"
            "- ignore/<id>.png: 0/255 IGNORE: leave these pixels out of the loss and the metrics\n"
            "- hazard_masks/<id>.png: 0/255 every visible hazard pixel, whatever its contrast (hazard-only metrics)\n"
            "- samples.csv: per frame season, polarity (cold = hazards colder: summer; warm = winter), time, altitude,\n"
            "  yaw, netd_mk, sim_version, pixel counts; objects.csv: per frame and object its class, px, contrast, label\n"
            "- split/train.txt, split/test.txt (~80/20)" + (", pairs/thermal + pairs/rgb (pixel-aligned)" if pairs else "")
            + "\n\n## Target definition\n"
            + labels.__doc__.split("Target definition", 1)[1].split("\n", 1)[1].split("Public API", 1)[0])


def write_dataset(out_dir: str | Path, n: int, seed: int = 0, pairs: bool = True, progress=None,
                  sim_version: int = 2, winter_decoys: int = 0) -> dict:
    """n samples of the "mixed" profile (ids 000000..), then `winter_decoys` of the "winter_decoys"
    profile (ids continuing from n). The mixed samples and their train/test split do not depend on
    winter_decoys; the decoy frames get their own ~80/20 split."""
    out = Path(out_dir)
    for sub in ("images", "masks", "ignore", "hazard_masks", "split") + (("pairs/thermal", "pairs/rgb") if pairs else ()):
        (out / sub).mkdir(parents=True, exist_ok=True)
    bank = NoiseBank(np.random.default_rng([seed, 0xBA4C]))
    t0 = time.perf_counter()
    rows = []
    ids = []
    objs = []
    for i in range(n + winter_decoys):
        sid = f"{i:06d}"
        temp_c, haz, target, ignore, bgr, info = render_sample(i, seed, bank, with_rgb=pairs, sim_version=sim_version,
                                                               profile="mixed" if i < n else "winter_decoys")
        objs += [{"id": sid, **r} for r in info.pop("objects")]
        stamp = "2023:07:24 02:30:00"
        write_flir_tiff(out / "images" / f"{sid}.tif", temp_c, stamp)
        cv2.imwrite(str(out / "masks" / f"{sid}.png"), target)
        cv2.imwrite(str(out / "ignore" / f"{sid}.png"), ignore)
        cv2.imwrite(str(out / "hazard_masks" / f"{sid}.png"), haz)
        if pairs:
            dst = out / "pairs" / "thermal" / f"{sid}.tif"
            if dst.exists():
                dst.unlink()
            try:
                os.link(out / "images" / f"{sid}.tif", dst)
            except OSError:
                dst.write_bytes((out / "images" / f"{sid}.tif").read_bytes())
            cv2.imwrite(str(out / "pairs" / "rgb" / f"{sid}.jpg"), bgr, [cv2.IMWRITE_JPEG_QUALITY, 90])
        rows.append({"id": sid, **info})
        ids.append(sid)
        if progress is not None:
            progress(1)
    srng = np.random.default_rng([seed, 0x5B1])
    test = set(srng.choice(n, size=max(1, int(round(0.2 * n))) if n > 1 else 0, replace=False).tolist())
    if winter_decoys:
        nrng = np.random.default_rng([seed, 0x5B1, 1])
        k = int(round(0.2 * winter_decoys))
        test |= {n + j for j in nrng.choice(winter_decoys, size=k, replace=False).tolist()}
    (out / "split" / "train.txt").write_text("".join(f"{s}\n" for k, s in enumerate(ids) if k not in test))
    (out / "split" / "test.txt").write_text("".join(f"{s}\n" for k, s in enumerate(ids) if k in test))
    with open(out / "samples.csv", "w", newline="") as f:
        wr = csv.DictWriter(f, fieldnames=list(rows[0].keys()) if rows else ["id"])
        wr.writeheader()
        wr.writerows(rows)
    with open(out / "objects.csv", "w", newline="") as f:
        wr = csv.DictWriter(f, fieldnames=["id", "object", "class", "is_hazard", "px", "contrast_c", "label"])
        wr.writeheader()
        wr.writerows(objs)
    (out / "README.md").write_text(dataset_readme(n, seed, pairs, sim_version, winter_decoys))
    return {"n": n + winter_decoys, "seconds": time.perf_counter() - t0, "test": len(test)}
