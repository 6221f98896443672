"""Same scene + seed -> byte-identical files; another seed -> different files; workers change nothing."""

from __future__ import annotations

import hashlib

import pytest

from levee_inspect.synth.scene import scene_from_dict

MINI = {"seed": 11, "strip_length_m": 14, "n_lines": 1, "rgb_scale": 0.05, "n_hazards": 2, "n_decoys": 2,
        "lidar_points_target": 5000}


def _digest(root):
    return {str(p.relative_to(root)): hashlib.sha256(p.read_bytes()).hexdigest() for p in sorted(root.rglob("*")) if p.is_file()}


@pytest.fixture(scope="module")
def mini_a(tmp_path_factory):
    from levee_inspect.synth.writer import write_flight

    out = tmp_path_factory.mktemp("mini_a")
    write_flight(scene_from_dict(MINI), out)
    return _digest(out)


def test_same_seed_same_bytes(tmp_path, mini_a):
    from levee_inspect.synth.writer import write_flight

    write_flight(scene_from_dict(MINI), tmp_path / "b")
    assert _digest(tmp_path / "b") == mini_a and len(mini_a) > 15
    write_flight(scene_from_dict({**MINI, "seed": 12}), tmp_path / "c")
    dc = _digest(tmp_path / "c")
    for name in ("thermal/TIR_0000.tif", "lidar/strip_000.laz", "truth/hazards.geojson", "pos/trajectory.csv"):
        assert dc[name] != mini_a[name], name


def test_workers_do_not_change_output(tmp_path, mini_a):
    from levee_inspect.synth.writer import write_flight

    write_flight(scene_from_dict(MINI), tmp_path / "w2", workers=2)
    assert _digest(tmp_path / "w2") == mini_a
