"""Thermal (LWIR) model: surface temperature, emissivity, sensor effects, FLIR TIFF writing.

Model. True surface temperature T = T_air(hour) + gain * sun_on_surface * (1 - 0.8 shade)
+ night_offset * (1 - S) + moisture texture; flowing water (seepage, piping, backflow, leakage)
stays near the source water temperature (river + 1 K in summer, groundwater 4.5 C in winter)
mixed by its water content; standing water (puddles) drifts toward the air temperature (paper
4.2: stagnant water reads warmer than flowing water). The camera sees the apparent temperature
of broadband radiance eps * T^4 + (1 - eps) * T_sky^4, so low-emissivity metal roofs and vehicles
read as cold as the sky they reflect.
Sensor (FLIR Vue Pro R 640): optical blur (Gaussian, 0.6 px), motion blur over the bolometer
time constant (10 ms) along the flight direction, residual vignetting (-0.5 K at the corners),
fixed-pattern noise (per-pixel and column offsets, fixed per camera), temporal NETD noise.

Simulator v2 (world.tex2 set, cfg.sim_version 2): the per-material texture of
levee_inspect.synth.texture replaces the crop-row term, the moisture field is stretched to metre
scale and damped at night, seeps and boils are graded (_grade), and render_thermal takes a
levee_inspect.synth.sensor.VuePro as `fpn` (PSF, column FPN, NUC drift, 14-bit) instead of the
Gaussian-blur + white-FPN sensor above.

Public API:
- ThermalEnv.from_world(world) ; apparent_temp_c(world, sample, env) -> (N,) float32 deg C
- render_thermal(world, camera, pose_s, rng, fpn=None, speed_mps=0, step=1, sensor=True)
    -> (temp_c (H, W) float32 deg C, sample)  pose_s in scene coordinates
- make_fpn(rng, shape, netd_mk) -> (H, W) float32 K ; apply_sensor(temp_c, ...) -> (H, W) float32
- counts_from_temp_c(temp_c) -> (H, W) uint16 ; write_flir_tiff(path, temp_c, datetime_str, emissivity)
- annotate_contrasts(world): sets delta_t_c and cold on every object.
"""

from __future__ import annotations

import json
from dataclasses import dataclass

import cv2
import numpy as np

from levee_inspect.synth.shapes import Channel
from levee_inspect.synth.terrain import (
    M_ASPHALT,
    M_CROP,
    M_DITCH,
    M_GRASS,
    M_GRAVEL,
    M_RIPRAP,
    M_RIVER,
    M_SOIL,
    M_WETGRASS,
)

TIFF_SCALE = 0.04
TIFF_OFFSET_C = -273.15
SIGMA = 5.670374419e-8

# material -> (solar gain K at full sun, night offset K, emissivity, texture amplitude K)
SUMMER_MAT = {
    M_CROP: (7.0, -1.5, 0.97, 0.7),
    M_SOIL: (18.0, -3.0, 0.95, 1.4),
    M_GRASS: (9.0, -2.0, 0.97, 0.9),
    M_DITCH: (5.0, -1.0, 0.97, 0.8),
    M_GRAVEL: (15.0, -2.5, 0.93, 1.0),
    M_ASPHALT: (22.0, -1.0, 0.95, 0.6),
    M_WETGRASS: (3.0, -1.0, 0.98, 0.5),
    M_RIVER: (0.0, 0.0, 0.98, 0.15),
    M_RIPRAP: (16.0, 0.5, 0.95, 0.6),  # v2 only: stones keep the day's heat into the evening
}
# under snow (winter) the fields and slopes behave like snow; roads are cleared
WINTER_MAT = {
    M_CROP: (2.5, -2.0, 0.98, 0.5),
    M_SOIL: (2.5, -2.0, 0.98, 0.5),
    M_GRASS: (2.5, -2.0, 0.98, 0.6),
    M_DITCH: (2.0, -1.5, 0.98, 0.5),
    M_GRAVEL: (5.0, -2.0, 0.95, 0.8),
    M_ASPHALT: (8.0, -1.0, 0.95, 0.6),
    M_WETGRASS: (2.0, -1.0, 0.98, 0.5),
    M_RIVER: (0.0, 0.0, 0.98, 0.1),
    M_RIPRAP: (5.0, -1.0, 0.95, 0.6),
}
OBJ = {  # object class -> (gain, night offset, emissivity, texture K)
    "tree": (2.0, 0.5, 0.98, 0.6),
    "metal_roof": (28.0, -6.0, 0.12, 0.3),
    "building": (17.0, -1.0, 0.92, 0.4),
    "vehicle": (20.0, -4.0, 0.55, 0.5),
    "well": (15.0, -2.0, 0.60, 0.3),
}


@dataclass
class ThermalEnv:
    season: str
    t_air_c: float
    t_sky_c: float
    t_river_c: float
    t_seep_c: float
    sun_vec: np.ndarray  # (3,) unit vector toward the sun (scene ENU)
    s_flat: float  # sin(sun elevation), 0 at night
    polarity: float  # +1: hazards are cold (summer), -1: warm (winter)

    @classmethod
    def from_world(cls, world) -> ThermalEnv:
        cfg = world.cfg
        h = cfg.time_of_day
        el, az = np.radians(world.sun_el_deg), np.radians(world.sun_az_deg)
        s_flat = max(0.0, float(np.sin(el)))
        sv = np.array([np.cos(el) * np.sin(az), np.cos(el) * np.cos(az), np.sin(el)])
        diurnal = float(np.sin(np.pi * (h - 9.0) / 12.0))
        if cfg.season == "summer":
            return cls("summer", 25.0 + 5.0 * diurnal, -15.0, 19.0, 20.0, sv, s_flat, 1.0)
        return cls("winter", -12.0 + 4.0 * diurnal, -35.0, 1.5, 4.5, sv, s_flat, -1.0)

    @property
    def mat_table(self):
        return SUMMER_MAT if self.season == "summer" else WINTER_MAT


def _apparent(t_c: np.ndarray, eps: np.ndarray, t_sky_c: float) -> np.ndarray:
    tk = t_c + 273.15
    rad = eps * tk**4 + (1.0 - eps) * (t_sky_c + 273.15) ** 4
    return (rad ** 0.25 - 273.15).astype(np.float32)


PLUME_GRADE = (0.9, 0.3)  # v2: share of the boil's water in its plume at the boil and at the plume's end
TRICKLE_GRADE = (1.0, 0.7)  # v2: the same along a routed leakage trickle, from its source to its end
BACKFLOW_FLOOR = 0.7  # v2: share of the well's water at the far end of a backflow film


def _grade(world, o, x: np.ndarray, y: np.ndarray):
    """v2 hazard physics: 1 (v1, and flowing water without structure) or the share of the source's
    water reaching each point: a seep grades from its source (0.45 at its far end, mottled); a
    backflow from its well over its reach along the ditch (BACKFLOW_FLOOR at its far end: fresh water
    welling out in volume, mottled); a boil is full water inside core_r and its ring of wet, disturbed
    soil drops to 0.35 outward; its plume carries 0.9 of the boil's water at the boil, falling linearly
    to 0.3 at its end (the water warms or cools toward the ground as it runs); a routed trickle falls
    from 1 to 0.7."""
    if getattr(world, "tex2", None) is None:
        return 1.0
    if o.source_xy is not None:
        dist = np.hypot(x - o.source_xy[0], y - o.source_xy[1])
        L, floor = max(o.shape.size_m, 0.5), 0.45
        if o.cls == "backflow" and isinstance(o.shape, Channel):  # its reach along the ditch from the well
            c = o.shape.points
            L = max(float(np.hypot(c[:, 0] - o.source_xy[0], c[:, 1] - o.source_xy[1]).max()), 0.5)
            floor = BACKFLOW_FLOOR
        mottle = 0.88 + 0.12 * world.tex2(1, x, y, 0.06)
        return np.clip((floor + (1 - floor) * np.exp(-dist / (0.45 * L))) * mottle, 0.2, 1.0).astype(np.float32)
    if o.core_r > 0:
        disk = o.shape.a if o.plume is not None else o.shape
        dist = np.hypot(x - disk.cx, y - disk.cy)
        outer = max(disk.r - o.core_r, 1e-3)
        ring = 0.35 + 0.45 * np.clip(1.0 - (dist - o.core_r) / outer, 0, 1)
        g = np.where(dist <= o.core_r, 1.0, ring)
        if o.plume is not None:
            out = np.nonzero(dist > o.core_r)[0]
            if out.size:
                hi, lo = PLUME_GRADE
                pv = hi + (lo - hi) * o.plume.along(x[out], y[out])
                # in the ring the wetter of ring and plume; beyond the ring the plume alone
                g[out] = np.where(dist[out] > disk.r, pv, np.maximum(g[out], pv))
        return g.astype(np.float32)
    if o.cls == "leakage" and isinstance(o.shape, Channel):  # a routed trickle warms or cools as it runs
        hi, lo = TRICKLE_GRADE
        return (hi + (lo - hi) * o.shape.along(x, y)).astype(np.float32)
    return 1.0


def apparent_temp_c(world, s, env: ThermalEnv | None = None) -> np.ndarray:
    """(N,) float32 apparent (camera-read, emissivity 1) temperature at the Sample points."""
    env = env or ThermalEnv.from_world(world)
    n = s.x.size
    tab = env.mat_table
    lut = np.zeros((256, 4), np.float32)
    for code, vals in tab.items():
        lut[code] = vals
    props = lut[s.mat]
    gain, night, eps, tex = (np.ascontiguousarray(props[:, i]) for i in range(4))
    nrm = world.levee.normal(s.x, s.y)
    sun_on = np.clip(nrm @ env.sun_vec, 0.0, None).astype(np.float32) if env.s_flat > 0 else np.zeros(n, np.float32)
    shade = np.zeros(n, np.float32)
    wet = np.zeros(n, np.float32)  # flowing-water fraction
    still = np.zeros(n, np.float32)  # standing-water fraction
    well = np.zeros(n, np.float32)
    for i, idx, m in s.layers:
        o = world.objects[i]
        if o.cls == "shadow":
            if o.core is not None:  # v2: full shade in the shadow now, lag_shade where it lay earlier
                from levee_inspect.synth.shapes import membership

                m = np.maximum(membership(o.core.sd(s.x[idx], s.y[idx]), o.edge_m), o.lag_shade * m)
            shade[idx] = np.maximum(shade[idx], m)
        elif o.cls == "well":
            well[idx] = np.maximum(well[idx], m)
        elif o.flowing:
            wc = o.water_content * _grade(world, o, s.x[idx], s.y[idx])
            wet[idx] = np.maximum(wet[idx], m * wc)
        elif o.water_content > 0:
            still[idx] = np.maximum(still[idx], m * o.water_content)
    # moisture / compaction texture: low spatial frequencies only (thermal diffusion smooths the rest)
    b = world.bank
    t1 = b.sample(0, s.x, s.y, 0.08)
    t2 = b.sample(1, s.x, s.y, 0.03)
    v2 = getattr(world, "tex2", None) is not None
    if not v2:
        rows = world.levee.crop_rows(s.x, s.y).astype(np.float32)
        t = env.t_air_c + gain * sun_on * (1.0 - 0.8 * shade) + night * (1.0 - env.s_flat) + tex * (0.8 * t1 + 0.3 * t2)
        t = t + np.where(s.mat == M_CROP, -0.6 * rows * env.s_flat, 0.0).astype(np.float32)
        t = np.where(s.mat == M_RIVER, env.t_river_c + 0.15 * t1, t)
    else:
        from levee_inspect.synth.texture import terrain_delta

        sun_eff = (sun_on * (1.0 - 0.8 * shade)).astype(np.float32)
        dtex, deps = terrain_delta(world, s, env, sun_eff)
        from levee_inspect.synth.texture import LOWFREQ

        t1b = b.sample(0, s.x, s.y, 0.25)  # the same 1/f^3 field, stretched: metre-scale swells, no 1 m blobs
        # moisture and compaction show through the solar heating: at night the ground evens out
        lf = LOWFREQ * (0.3 + 0.7 * env.s_flat)
        t = env.t_air_c + gain * sun_eff + night * (1.0 - env.s_flat) + tex * (lf * t1b + 0.1 * t2) + dtex
        t = np.where(s.mat == M_RIVER, env.t_river_c + 0.15 * t1 + dtex, t)
        eps = eps + deps
    # iron well covers
    g, no, e, _ = OBJ["well"]
    t_well = env.t_air_c + g * sun_on + no * (1 - env.s_flat)
    t = t + well * (t_well - t)
    eps = eps + well * (e - eps)
    # standing water: warmed toward (and above) the air temperature, frozen in winter
    t_still = env.t_air_c + (3.0 * env.s_flat if env.season == "summer" else 1.0)
    t = t + still * (t_still - t)
    eps = eps + still * (0.98 - eps)
    # flowing water keeps its source temperature
    t = t + wet * (env.t_seep_c + 0.25 * t2 - t)
    eps = eps + wet * (0.98 - eps)
    # tall objects on top
    has = s.top >= 0
    if has.any():
        idx = np.nonzero(has)[0]
        cls = np.array([world.objects[i].cls for i in s.top[idx]])
        for c in np.unique(cls):
            g, no, e, ta = OBJ[c]
            sub = idx[cls == c]
            flat_sun = env.s_flat if c != "tree" else env.s_flat
            tt = env.t_air_c + g * flat_sun + no * (1 - env.s_flat) + ta * b.sample(3, s.x[sub], s.y[sub], 0.05)
            if v2 and c == "tree":
                from levee_inspect.synth.texture import tree_delta

                tops = s.top[sub]
                for j in np.unique(tops):
                    q = tops == j
                    tt[q] = tt[q] + tree_delta(world, world.objects[int(j)], s.x[sub][q], s.y[sub][q], env)
            mm = s.top_m[sub]
            t[sub] = t[sub] + mm * (tt - t[sub])
            eps[sub] = eps[sub] + mm * (e - eps[sub])
    return _apparent(t.astype(np.float32), eps, env.t_sky_c)


def make_fpn(rng: np.random.Generator, shape: tuple[int, int], netd_mk: float) -> np.ndarray:
    """(H, W) float32 K: fixed-pattern offsets (pixel + column) that stay after the camera's NUC."""
    s = netd_mk / 1000.0
    h, w = shape
    px = rng.normal(0, 0.5 * s, shape)
    col = rng.normal(0, 0.4 * s, (1, w))
    row = rng.normal(0, 0.2 * s, (h, 1))
    return (px + col + row).astype(np.float32)


def apply_sensor(temp_c: np.ndarray, rng: np.random.Generator, netd_mk: float, fpn: np.ndarray | None,
                 motion_px: float = 0.0, blur_px: float = 0.6, vignette_k: float = 0.5) -> np.ndarray:
    """Optics and detector on an ideal (H, W) apparent-temperature image (deg C)."""
    out = cv2.GaussianBlur(temp_c.astype(np.float32), (0, 0), blur_px)
    if motion_px > 0.3:
        # the bolometer integrates while the scene slides along the image v axis (flight direction)
        n = int(np.ceil(motion_px)) * 2 + 1
        k = np.zeros((n, 1), np.float32)
        c = n // 2
        taps = np.arange(n) - c
        w = np.exp(-np.clip(taps, 0, None) / max(motion_px, 1e-3)) * (taps >= 0)
        k[:, 0] = w / w.sum()
        out = cv2.filter2D(out, -1, k, borderType=cv2.BORDER_REFLECT)
    h, w = out.shape
    yy, xx = np.mgrid[0:h, 0:w].astype(np.float32)
    r2 = ((xx - (w - 1) / 2) / ((w - 1) / 2)) ** 2 + ((yy - (h - 1) / 2) / ((h - 1) / 2)) ** 2
    out = out - vignette_k * r2 / 2.0
    if fpn is not None:
        out = out + fpn
    out = out + rng.normal(0, netd_mk / 1000.0, out.shape).astype(np.float32)
    return out.astype(np.float32)


def render_thermal(world, camera, pose_s, rng: np.random.Generator, fpn=None,
                   speed_mps: float = 0.0, step: int = 1, sensor: bool = True, netd_mk: float | None = None,
                   frame_index: int = 0):
    """Render one thermal frame. Returns ((H, W) float32 deg C, Sample of the pixel points).

    fpn: a (H, W) fixed pattern (simulator v1 sensor) or a levee_inspect.synth.sensor.VuePro (v2:
    PSF, column noise, NUC drift, 14-bit); frame_index counts frames for the NUC drift."""
    pts = world.raycast(camera, pose_s, step=step)
    s = world.sample(pts[..., 0], pts[..., 1], pts[..., 2])
    t = apparent_temp_c(world, s).reshape(camera.height, camera.width)
    if sensor:
        alt = max(float(pose_s.center_w[2] - np.median(pts[..., 2])), 1.0)
        gsd = camera.gsd_m(alt)
        from levee_inspect.synth.sensor import VuePro

        if isinstance(fpn, VuePro):
            t = fpn.apply(t, rng, frames_since_nuc=frame_index % fpn.nuc_interval, motion_px=speed_mps * 0.010 / gsd)
            return t, s
        t = apply_sensor(t, rng, world.cfg.netd_mk if netd_mk is None else netd_mk, fpn,
                         motion_px=speed_mps * 0.010 / gsd)
    return t, s


def counts_from_temp_c(temp_c: np.ndarray) -> np.ndarray:
    """(H, W) uint16 FLIR high-gain counts: round((T_C + 273.15) / 0.04)."""
    return np.clip(np.round((temp_c.astype(np.float64) - TIFF_OFFSET_C) / TIFF_SCALE), 0, 65535).astype(np.uint16)


def write_flir_tiff(path, temp_c: np.ndarray, datetime_str: str, emissivity: float = 1.0) -> None:
    """uint16 radiometric TIFF with Make/Model/DateTime tags and the radiometric JSON description."""
    import tifffile

    desc = json.dumps({"radiometric": {"scale": TIFF_SCALE, "offset_c": TIFF_OFFSET_C},
                       "emissivity": float(emissivity), "simulated": True}, sort_keys=True)
    tifffile.imwrite(
        str(path), counts_from_temp_c(temp_c), photometric="minisblack", description=desc, metadata=None,
        software=False, datetime=datetime_str,
        extratags=[(271, "s", 0, "FLIR", True), (272, "s", 0, "Vue Pro R 640", True)],
    )


def annotate_contrasts(world, indices=None) -> None:
    """delta_t_c of every object: mean apparent T inside its outline minus a 1.5 m ring outside;
    cold = True when that contrast has the hazard polarity (colder in summer, warmer in winter)."""
    env = ThermalEnv.from_world(world)
    sel = range(len(world.objects)) if indices is None else indices
    for k in sel:
        o = world.objects[int(k)]
        x0, y0, x1, y1 = o.shape.bbox
        pad = 1.5
        step = (max(x1 - x0, y1 - y0) + 2 * pad) / 48
        hw = getattr(o.shape, "hw", None)
        if hw is not None:  # a trickle a few cm wide needs a fine grid to be hit at all
            step = max(min(step, 0.7 * hw), np.sqrt((x1 - x0 + 2 * pad) * (y1 - y0 + 2 * pad) / 60000))
        xs, ys = np.meshgrid(np.arange(x0 - pad, x1 + pad, step), np.arange(y0 - pad, y1 + pad, step))
        xs, ys = xs.ravel(), ys.ravel()
        sd = o.shape.sd(xs, ys)
        zs, top, top_m = world.surface_z(xs, ys, with_top=True)
        s = world.sample(xs, ys, zs)
        t = apparent_temp_c(world, s, env)
        inside = sd > 0
        ring = (sd < -0.1) & (sd > -pad)
        if o.height_m <= 0:
            # a flat object is judged where it is visible (not under a canopy)
            inside &= s.top < 0
            ring &= s.top < 0
        if inside.sum() < 1 or ring.sum() < 1:
            o.delta_t_c, o.cold = 0.0, False
            continue
        o.delta_t_c = float(np.median(t[inside]) - np.median(t[ring]))
        o.cold = bool(env.polarity * o.delta_t_c < -1.0) if not o.is_hazard else bool(env.polarity * o.delta_t_c < 0)
