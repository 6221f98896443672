"""Tiny simulated flights shared by the synth tests (module scope: generated once per session)."""

from __future__ import annotations

import pytest

TINY = {
    "seed": 5,
    "strip_length_m": 36,
    "n_lines": 1,
    "rgb_scale": 0.08,
    "n_hazards": 5,
    "hazard_mix": {"seepage": 0.3, "piping": 0.3, "backflow": 0.2, "leakage": 0.2},
    "n_decoys": 4,
    "nuc_interval_frames": 3,
    "nuc_delay_s": [0.3, 0.5],
    "trigger_baseline_s": 0.15,
    "lidar_points_target": 30000,
}


@pytest.fixture(scope="session")
def tiny_cfg():
    from levee_inspect.synth.scene import scene_from_dict

    return scene_from_dict(dict(TINY))


@pytest.fixture(scope="session")
def tiny_flight(tmp_path_factory, tiny_cfg):
    from levee_inspect.synth.writer import write_flight

    out = tmp_path_factory.mktemp("tiny_flight")
    info = write_flight(tiny_cfg, out)
    return out, info
