"""ingest (flight): index the flight folder, pair thermal and RGB frames by trigger time,
interpolate the POS at each trigger, record delta_t_i = t_TIR - t_RGB (paper 3.3.2), and
list every file not used with its reason. A DJI flight folder (no POS, no trigger log, DJI XMP
poses in the photos: levee_inspect.io.dji_flight) gets the same frame table from the photos'
own XMP / EXIF poses and capture times."""

from __future__ import annotations

import hashlib
from pathlib import Path

import numpy as np
from pydantic import Field

from levee_inspect.config import StageConfig, canonical_json
from levee_inspect.errors import InputError
from levee_inspect.io.artifacts import ingest as ingest_art
from levee_inspect.pipeline import FlightStage


class IngestConfig(StageConfig):
    max_pair_dt_s: float = Field(1.0, gt=0, description="largest |t_TIR - t_RGB| for a pair")
    pos_gap_factor: float = Field(5.0, gt=1, description="a POS interval > factor x median dt is a gap")
    dji_takeoff_h_m: float | None = Field(
        None, description="DJI flight folder: the take-off point's height in the flight CRS's datum (m); "
                          "camera z = this + RelativeAltitude instead of AbsoluteAltitude")


# per frame-table layout: where the "no usable thermal frame" error says it is, its hint, and
# the summary's note on the poses
_LAYOUTS = {
    "pos_triggers": ("", "see the reasons; fix the POS/trigger files or the frames", ""),
    "dji_xmp": (" in the DJI flight", "see the reasons (docs/ingest.md, DJI M3T flight folder)", " (DJI XMP poses)"),
}


class Ingest(FlightStage):
    name = "ingest"
    version = "1"
    Config = IngestConfig
    inputs = ("flight",)
    records_flight_location = True

    def file_inputs(self, flight_dir: Path) -> dict[str, Path]:
        from levee_inspect.io.flight import rig_path

        p = rig_path(flight_dir)
        return {f"rig {p.name}": p} if p is not None else {}

    def run(self, inputs, out_dir: Path, ctx):
        from levee_inspect.io.events import read_triggers
        from levee_inspect.io.flight import load_flight
        from levee_inspect.io.frames import build_frame_table
        from levee_inspect.io.pos import Trajectory

        flight = load_flight(inputs["flight"])
        if not flight.thermal_files:
            raise InputError("no thermal frame in the flight", path=flight.root / "thermal",
                             hint="expected FLIR R-JPEG (*.jpg) or radiometric TIFF (*.tif)")
        from levee_inspect.io.dji_flight import is_dji_layout

        if is_dji_layout(flight):
            return self._run_dji(flight, out_dir, ctx)
        if flight.pos_path is None or not Path(flight.pos_path).is_file():
            raise InputError("no POS trajectory", path=flight.root / "pos" / "trajectory.csv",
                             hint="or DJI photos with their XMP poses (docs/ingest.md, DJI M3T flight folder)")
        if flight.triggers_path is None or not Path(flight.triggers_path).is_file():
            raise InputError("no trigger log", path=flight.root / "events" / "triggers.csv")
        traj = Trajectory.from_csv(flight.pos_path, flight.crs, gap_factor=self.config.pos_gap_factor)
        triggers = read_triggers(flight.triggers_path)
        rows, skipped = build_frame_table(flight, traj, triggers, max_pair_dt_s=self.config.max_pair_dt_s)
        # garbled POS rows are left out (the interval around them is checked like any gap)
        pos_skipped = [{"file": str(flight.pos_path), "camera": "pos",
                        "reason": f"line {r['line']}: {r['reason']} (row left out)"} for r in traj.skipped_rows]
        return self._write_frame_table(
            flight, "pos_triggers", rows, skipped, out_dir, ctx,
            info={
                "trajectory_xy": traj.xyz_w[:: max(1, len(traj.xyz_w) // 400), :2].tolist(),
                "pos_gaps": traj.gaps,
                # the lowest and the median POS height: without LiDAR or a DEM, the ground is taken
                # at the take-off height (the lowest point of a log that starts on the ground)
                "pos_z_min_m": float(traj.xyz_w[:, 2].min()),
                "pos_z_median_m": float(np.median(traj.xyz_w[:, 2])),
            },
            summary_extra={"pos_rows_skipped": traj.skipped_rows} if traj.skipped_rows else {},
            skipped_extra=pos_skipped)

    def _run_dji(self, flight, out_dir: Path, ctx):
        """A DJI flight folder: poses and times from each photo's XMP / EXIF (io.dji_flight)."""
        from levee_inspect.io.dji_flight import build_dji_frame_table

        rows, skipped, meta = build_dji_frame_table(flight, max_pair_dt_s=self.config.max_pair_dt_s,
                                                    takeoff_h_m=self.config.dji_takeoff_h_m)
        return self._write_frame_table(
            flight, "dji_xmp", rows, skipped, out_dir, ctx,
            info={
                "trajectory_xy": meta["trajectory_xy"],
                "pos_gaps": [],
                # without LiDAR or a DEM the ground is flat at the take-off height: from the XMP
                # (AbsoluteAltitude - RelativeAltitude), not from the lowest photo
                "pos_z_min_m": meta["takeoff_h_m"],
                "pos_z_median_m": meta["z_median_m"],
                "dji": {k: v for k, v in meta.items() if k != "trajectory_xy"},
            },
            summary_extra={"layout": "dji_xmp",
                           **{k: v for k, v in meta.items() if k not in ("trajectory_xy", "layout")}})

    def _write_frame_table(self, flight, layout: str, rows: list[dict], skipped: list[dict], out_dir: Path, ctx,
                           info: dict, summary_extra: dict, skipped_extra: list[dict] = ()) -> dict:
        """What both layouts do with their frame table: the one-line error when no frame is usable,
        the frame digests, frames.json, flight.json (the flight's own block, `layout`, then the
        layout's info), the pairing summary (+ summary_extra) and the stage's result; the files
        in skipped_extra (e.g. garbled POS rows) are listed after the frames skipped."""
        where, hint, how = _LAYOUTS[layout]
        if not rows:
            reasons = "; ".join(sorted({s["reason"] for s in skipped}))[:300]
            raise InputError(f"no usable thermal frame{where} ({len(skipped)} file(s) skipped: {reasons})",
                             path=flight.root, hint=hint)
        from levee_inspect.io.frames import pairing_summary

        digests = self._digests(rows, ctx)
        ingest_art.write_frame_table(out_dir, rows)
        ingest_art.write_flight_info(out_dir, {**self._flight_info(flight, rows), "layout": layout, **info})
        summary = pairing_summary(flight, rows, skipped)
        summary.update(summary_extra)
        return {
            "frames": [r["stem"] for r in rows],
            "frame_digests": digests,
            "skipped": skipped + list(skipped_extra),
            "summary": f"{len(rows)} of {len(flight.thermal_files)} thermal frames paired{how}",
            "run_json": {"ingest": summary},
        }

    @staticmethod
    def _digests(rows: list[dict], ctx) -> dict[str, str]:
        hash_file = ctx.get("hash_file")
        digests = {}
        for r in rows:
            h = hashlib.sha256(canonical_json(r).encode())
            for k in ("thermal_path", "rgb_path"):
                if r[k] is None:  # a thermal-only flight
                    continue
                h.update((hash_file(Path(r[k])) if hash_file else str(Path(r[k]).stat().st_mtime_ns)).encode())
            digests[r["stem"]] = h.hexdigest()
            r["file_digest"] = digests[r["stem"]]
        return digests

    @staticmethod
    def _flight_info(flight, rows: list[dict]) -> dict:
        return {
            "root": str(flight.root.resolve()),
            "crs": flight.crs.to_string(),
            "crs_wkt": flight.crs.to_wkt(),
            "thermal_cam": flight.thermal_cam.to_dict(),
            "rgb_cam": flight.rgb_cam.to_dict(),
            "thermal_mount": {"lever_arm_m": list(flight.thermal_mount.lever_arm_m),
                              "boresight_deg": list(flight.thermal_mount.boresight_deg)},
            "rgb_mount": {"lever_arm_m": list(flight.rgb_mount.lever_arm_m),
                          "boresight_deg": list(flight.rgb_mount.boresight_deg)},
            "rig_extrinsics": flight.rig.get("extrinsics") or {},
            "lidar_files": [str(p) for p in flight.lidar_files],
            "has_rgb": any(r["rgb_path"] is not None for r in rows),
            "thermal_format": flight.thermal_format,
        }
