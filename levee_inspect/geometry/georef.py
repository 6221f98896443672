"""Georeferencing: pixel -> ray -> DSM intersection -> world -> WGS84, and world -> pixel.

Public API
----------
pixel_to_world(cam, pose, uv (N, 2), dsm: Raster, step_m=None, n_bisect=40) -> (N, 3) float64
    World points where each pixel's ray first meets the DSM; NaN rows where it meets nothing.
ground_points(cam, pose, uv (N, 2), dsm, method="fixed_point") -> (N, 3) float64
    The same intersection, fast: fixed point with the march as fallback (see below); what the
    frame stages use for many rays at once.
plane_points(cam, pose, uv (N, 2), z) -> (N, 3) float64
    Where each pixel's ray meets the horizontal plane at height z.
ground_or_plane_points(cam, pose, uv (N, 2), dsm=None, ground_z=None) -> (N, 3) float64
    ground_points where the ray meets the DSM, the plane at ground_z (default: the hits' median
    height) where it does not or without a DSM; ValueError when there is neither a hit nor ground_z.
world_to_pixel(cam, pose, xyz (N, 3), dsm=None) -> (uv (N, 2) float64, visible (N,) bool)
    visible = in front of the camera and inside the image (pixel centres -0.5 .. W-0.5), and,
    with a dsm, not hidden behind the surface (the ray from the camera meets nothing first).
render_raster_in_frame(cam, pose, raster_values: Raster, dsm: Raster, out_shape=None,
                       method="fixed_point") -> (H, W) float32
    What a raster (e.g. LiDAR intensity_mean) looks like from the camera.
to_wgs84(crs, xyz (N, 3)) -> (lon_deg, lat_deg, h_m) arrays;  from_wgs84(crs, lon, lat, h) -> (N, 3)

cam: levee_inspect.geometry.camera.CameraModel; pose: levee_inspect.geometry.pose.CameraPose;
Raster: levee_inspect.geometry.rasters.Raster (heights in metres in the same world CRS).

Ray-DSM intersection (pixel_to_world, and the fallback of render_raster_in_frame): each ray is
marched downward from the DSM's highest z to its lowest, in steps of step_m along the ray
(default: half a DSM cell measured horizontally, never more than 0.5 m of height), sampling the
DSM bilinearly; the first step where the ray passes from above to at-or-below the surface brackets
the hit, which bisection then refines to ~1e-6 m. NaN DSM cells (holes, voids) are treated as
"not the surface here", so a ray goes through a hole and hits what lies beyond, and a ray that
only meets holes gives NaN. Because the first crossing wins, a ray that meets a tree canopy
stops there, as the camera sees it.

render_raster_in_frame, method "fixed_point": per pixel z <- DSM(ray at height z), started at the
median DSM height, 8 iterations. This converges where |DSM slope x tan(view angle)| < 1, i.e.
nearly everywhere from a nadir camera; pixels that have not converged to 1 cm (building or tree
edges) are recomputed by the march above. The raster is then sampled at the hit points (nearest
cell). NaN in raster_values (LiDAR voids) stays NaN in the render; pixels whose rays meet no DSM
are NaN. method "march" uses the march for every pixel (slower, exact).
"""

from __future__ import annotations

import numpy as np


def _rays_world(cam, pose, uv: np.ndarray) -> np.ndarray:
    return pose.cam_to_world_dirs(cam.rays(np.asarray(uv, dtype=np.float64).reshape(-1, 2)))


def _march(
    origins: np.ndarray,
    dirs: np.ndarray,
    dsm,
    step_m: float | None,
    n_bisect: int,
    block_samples: int = 4_000_000,
) -> np.ndarray:
    """First crossing of rays (N, 3) with the DSM by marching + bisection; (N, 3), NaN = no hit."""
    n = len(dirs)
    out = np.full((n, 3), np.nan)
    stats = dsm.finite_stats()
    if n == 0 or stats is None:
        return out
    zhi, zlo = stats[1] + 1e-3, stats[0] - 1e-3
    dz = dirs[:, 2]
    down = dz < -1e-12
    if step_m is None:
        # half a cell horizontally, at most 0.5 m vertically, in ray-length units
        horiz = np.sqrt(np.maximum(1.0 - dz * dz, 0.0))
        step_ray = np.minimum(0.5 * dsm.cell_m / np.maximum(horiz, 1e-9), 0.5 / np.maximum(-dz, 1e-9))
    else:
        step_ray = np.full(n, float(step_m))
    t0 = np.where(down, (origins[:, 2] - zhi) / np.where(down, -dz, 1.0), 0.0)
    t0 = np.maximum(t0, 0.0)
    t1 = np.where(down, (origins[:, 2] - zlo) / np.where(down, -dz, 1.0), 0.0)
    nsteps = np.where(down & (t1 > t0), np.ceil((t1 - t0) / step_ray).astype(np.int64) + 1, 0)
    idx_all = np.nonzero(nsteps > 0)[0]
    if len(idx_all) == 0:
        return out
    # Blocks of rays with a common number of steps keep the sample arrays bounded.
    order = idx_all[np.argsort(-nsteps[idx_all], kind="stable")]
    start = 0
    while start < len(order):
        k_max = int(nsteps[order[min(len(order) - 1, start)]])
        per = max(1, block_samples // max(k_max, 1))
        blk = order[start : start + per]
        k = int(nsteps[blk].max())
        start += len(blk)
        o, d = origins[blk], dirs[blk]
        ts = t0[blk, None] + np.arange(k)[None, :] * step_ray[blk, None]
        ts = np.minimum(ts, t1[blk, None])
        p = o[:, None, :] + ts[..., None] * d[:, None, :]
        surf = dsm.sample(p[..., :2].reshape(-1, 2)).reshape(len(blk), k)
        f = p[..., 2] - surf  # > 0 above the surface
        below = np.isfinite(f) & (f <= 0)
        prev_above = np.zeros_like(below)
        prev_above[:, 1:] = np.isfinite(f[:, :-1]) & (f[:, :-1] > 0)
        # a step that is below with a NaN (hole) step before it still counts: the ray came
        # down through a hole next to the surface; bracket it with the previous step anyway
        prev_nan = np.zeros_like(below)
        prev_nan[:, 1:] = ~np.isfinite(f[:, :-1])
        hit = below & (prev_above | prev_nan)
        hit[:, 0] = below[:, 0]
        has = hit.any(axis=1)
        first = np.argmax(hit, axis=1)
        rows = np.nonzero(has)[0]
        if len(rows) == 0:
            continue
        j = first[rows]
        hi = ts[rows, j]
        lo = np.where(j > 0, ts[rows, np.maximum(j - 1, 0)], ts[rows, j])
        oo, dd = o[rows], d[rows]
        for _ in range(n_bisect):
            mid = 0.5 * (lo + hi)
            pm = oo + mid[:, None] * dd
            fm = pm[:, 2] - dsm.sample(pm[:, :2])
            is_below = np.isfinite(fm) & (fm <= 0)
            hi = np.where(is_below, mid, hi)
            lo = np.where(is_below, lo, mid)
        out[blk[rows]] = oo + hi[:, None] * dd
    return out


def pixel_to_world(cam, pose, uv, dsm, step_m: float | None = None, n_bisect: int = 40) -> np.ndarray:
    """(N, 2) pixels -> (N, 3) world points on the DSM (NaN rows: no intersection)."""
    d = _rays_world(cam, pose, uv)
    o = np.broadcast_to(np.asarray(pose.center_w, dtype=np.float64), d.shape).copy()
    return _march(o, d, dsm, step_m, n_bisect)


def world_to_pixel(
    cam, pose, xyz, dsm=None, occlusion_tol_m: float | None = None
) -> tuple[np.ndarray, np.ndarray]:
    """(N, 3) world -> ((N, 2) pixels (u, v), (N,) visible: in front and inside the image).

    With a dsm, visible also requires that the pixel's ray does not meet the DSM before the
    point (z-buffer test by ray casting): a ground point under a tree crown is not visible.
    occlusion_tol_m (default: one DSM cell) absorbs the point lying slightly under the surface."""
    xyz = np.asarray(xyz, dtype=np.float64).reshape(-1, 3)
    pc = pose.world_to_cam(xyz)
    uv, front = cam.project(pc)
    inside = (
        (uv[:, 0] >= -0.5)
        & (uv[:, 0] <= cam.width - 0.5)
        & (uv[:, 1] >= -0.5)
        & (uv[:, 1] <= cam.height - 0.5)
    )
    vis = front & inside
    if dsm is not None and vis.any():
        tol = dsm.cell_m if occlusion_tol_m is None else float(occlusion_tol_m)
        idx = np.nonzero(vis)[0]
        d = xyz[idx] - pose.center_w
        dist = np.linalg.norm(d, axis=1)
        origins = np.broadcast_to(np.asarray(pose.center_w, dtype=np.float64), d.shape).copy()
        hit = _march(origins, d / dist[:, None], dsm, None, 30)
        hit_dist = np.linalg.norm(hit - pose.center_w, axis=1)
        blocked = np.isfinite(hit_dist) & (hit_dist < dist - tol)
        vis[idx[blocked]] = False
    return uv, vis


def _fixed_point(origins, dirs, dsm, z_start: float, iterations: int = 8):
    dz = dirs[:, 2]
    z = np.full(len(dirs), z_start)
    prev = z.copy()
    ok = dz < -1e-9
    for _ in range(iterations):
        t = (origins[:, 2] - z) / np.where(ok, -dz, 1.0)
        p = origins + t[:, None] * dirs
        zs = dsm.sample(p[:, :2])
        prev = z
        z = np.where(np.isfinite(zs), zs, np.nan)
    t = (origins[:, 2] - z) / np.where(ok, -dz, 1.0)
    pts = origins + t[:, None] * dirs
    converged = ok & np.isfinite(z) & (np.abs(z - prev) < 0.01)
    return pts, converged


def ground_points(cam, pose, uv, dsm, method: str = "fixed_point") -> np.ndarray:
    """(N, 2) pixels -> (N, 3) world points where their rays meet the DSM (NaN rows: no hit).

    method "fixed_point" (the fast one, see the module doc): z <- DSM(ray at height z) from the
    DSM's median height, 8 iterations, then the exact march for the rays that did not converge
    to 1 cm (tree and building edges); "march": the march for every ray (pixel_to_world with
    30 bisections). One call for many pixels is far cheaper than many calls for a few."""
    d = _rays_world(cam, pose, uv)
    o = np.broadcast_to(np.asarray(pose.center_w, dtype=np.float64), d.shape).copy()
    if method == "march":
        return _march(o, d, dsm, None, 30)
    if method != "fixed_point":
        raise ValueError(f"unknown method {method!r} (allowed: fixed_point, march)")
    stats = dsm.finite_stats()
    if stats is None or len(d) == 0:
        return np.full((len(d), 3), np.nan)
    pts, conv = _fixed_point(o, d, dsm, stats[2])
    bad = ~conv
    if bad.any():
        pts[bad] = _march(o[bad], d[bad], dsm, None, 30)
    return pts


def plane_points(cam, pose, uv, z: float) -> np.ndarray:
    """(N, 3) where each pixel's ray meets the horizontal plane at height z."""
    d = _rays_world(cam, pose, uv)
    c = np.asarray(pose.center_w, dtype=np.float64)
    return c + ((z - c[2]) / d[:, 2])[:, None] * d


def ground_or_plane_points(cam, pose, uv, dsm=None, ground_z: float | None = None) -> np.ndarray:
    """(N, 3): ground_points where the ray meets the DSM; elsewhere (or without a DSM) the plane at
    ground_z, by default the median height of the hits. ValueError with neither."""
    uv = np.asarray(uv, dtype=np.float64).reshape(-1, 2)
    pts = ground_points(cam, pose, uv, dsm) if dsm is not None else np.full((len(uv), 3), np.nan)
    miss = ~np.isfinite(pts).all(axis=1)
    if miss.any():
        z = ground_z if ground_z is not None else (float(np.median(pts[~miss, 2])) if (~miss).any() else None)
        if z is None:
            raise ValueError("no ray meets the DSM and no ground_z was given")
        pts[miss] = plane_points(cam, pose, uv[miss], z)
    return pts


def render_raster_in_frame(
    cam, pose, raster_values, dsm, out_shape=None, method: str = "fixed_point"
) -> np.ndarray:
    """(H, W) float32: raster_values sampled where each pixel's ray meets the DSM (see module doc)."""
    h, w = (cam.height, cam.width) if out_shape is None else (int(out_shape[0]), int(out_shape[1]))
    # out_shape other than the camera size renders through the same camera scaled to it
    cam_r = cam if (h, w) == (cam.height, cam.width) else cam.scaled(w / cam.width)
    vv, uu = np.mgrid[0:h, 0:w]
    uv = np.stack([uu.ravel(), vv.ravel()], axis=1).astype(np.float64)
    if dsm.finite_stats() is None:
        return np.full((h, w), np.nan, dtype=np.float32)
    pts = ground_points(cam_r, pose, uv, dsm, method=method)
    vals = np.full(len(pts), np.nan)
    good = np.isfinite(pts).all(axis=1)
    vals[good] = raster_values.sample(pts[good, :2], method="nearest")
    return vals.reshape(h, w).astype(np.float32)


def to_wgs84(crs, xyz) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """World (flight CRS, ellipsoidal h) -> (lon_deg, lat_deg, h_m)."""
    from pyproj import CRS, Transformer

    xyz = np.asarray(xyz, dtype=np.float64).reshape(-1, 3)
    tr = Transformer.from_crs(CRS.from_user_input(crs), CRS.from_epsg(4326), always_xy=True)
    lon, lat = tr.transform(xyz[:, 0], xyz[:, 1])
    return np.asarray(lon), np.asarray(lat), xyz[:, 2].copy()


def from_wgs84(crs, lon_deg, lat_deg, h_m) -> np.ndarray:
    """(lon_deg, lat_deg, h_m) -> (N, 3) world in the flight CRS (h kept as z)."""
    from pyproj import CRS, Transformer

    tr = Transformer.from_crs(CRS.from_epsg(4326), CRS.from_user_input(crs), always_xy=True)
    e, n = tr.transform(np.asarray(lon_deg, dtype=np.float64), np.asarray(lat_deg, dtype=np.float64))
    return np.stack(
        [np.atleast_1d(e), np.atleast_1d(n), np.atleast_1d(np.asarray(h_m, dtype=np.float64))], axis=1
    )
