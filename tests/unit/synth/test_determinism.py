"""Same scene + seed -> byte-identical files; another seed -> different files."""

from __future__ import annotations

import hashlib

from levee_inspect.synth.scene import scene_from_dict

MINI = {"seed": 11, "strip_length_m": 14, "n_lines": 1, "rgb_scale": 0.05, "n_hazards": 2, "n_decoys": 2,
        "lidar_points_target": 5000}


def _digest(root):
    return {str(p.relative_to(root)): hashlib.sha256(p.read_bytes()).hexdigest() for p in sorted(root.rglob("*")) if p.is_file()}


def test_same_seed_same_bytes(tmp_path, tiny_flight, tiny_cfg):
    from levee_inspect.synth.writer import write_flight

    out0, _ = tiny_flight
    write_flight(tiny_cfg, tmp_path / "a")
    da, d0 = _digest(tmp_path / "a"), _digest(out0)
    assert da == d0 and len(da) > 20
    write_flight(scene_from_dict({**MINI, "seed": 12}), tmp_path / "c")
    write_flight(scene_from_dict(MINI), tmp_path / "b")
    dc, db = _digest(tmp_path / "c"), _digest(tmp_path / "b")
    assert dc["thermal/TIR_0000.tif"] != db["thermal/TIR_0000.tif"]


def test_workers_do_not_change_output(tmp_path):
    from levee_inspect.synth.writer import write_flight

    write_flight(scene_from_dict(MINI), tmp_path / "w1", workers=1)
    write_flight(scene_from_dict(MINI), tmp_path / "w2", workers=2)
    assert _digest(tmp_path / "w1") == _digest(tmp_path / "w2")
