"""align.time_offset: pose reads the boresight the extrinsics stage fits only with extrinsics.boresight: true;
asking for pose without it is a one-line config error naming both keys and where pose was set."""

from pathlib import Path

import pytest

from levee_inspect.config import resolve_config
from levee_inspect.errors import ConfigError
from levee_inspect.pipeline import load_pipeline, resolve_pipeline_path

REPO = Path(__file__).resolve().parents[2]


def _resolve(files=(), sets=()):
    pipe = load_pipeline(resolve_pipeline_path("multilevel"))
    return resolve_config(pipe.config_classes(), [REPO / "configs" / "base.yaml", *files], list(sets))


def test_default_fits_no_boresight_and_resolves():
    cfg = _resolve()
    assert cfg.stages["extrinsics"].boresight is False and cfg.stages["align"].time_offset == "pos"


def test_pose_without_the_boresight_fit_names_both_keys_and_the_origin(tmp_path):
    with pytest.raises(ConfigError) as e:
        _resolve(sets=["align.time_offset=pose"])
    msg = e.value.one_line()
    assert "align.time_offset" in msg and "extrinsics.boresight" in msg and "--set align.time_offset=pose" in msg
    assert "\n" not in msg
    site = tmp_path / "site.yaml"
    site.write_text("align:\n  time_offset: pose\n")
    with pytest.raises(ConfigError) as e:
        _resolve(files=[site])
    assert e.value.path == str(site)


def test_pose_with_the_boresight_fit_resolves():
    cfg = _resolve(sets=["align.time_offset=pose", "extrinsics.boresight=true"])
    assert cfg.stages["align"].time_offset == "pose" and cfg.stages["extrinsics"].boresight is True


def test_raycast_needs_the_boresight_fit_too_and_the_preset_resolves():
    with pytest.raises(ConfigError) as e:
        _resolve(sets=["align.time_offset=raycast"])
    assert "raycast needs extrinsics.boresight: true" in e.value.one_line()
    cfg = _resolve(files=[REPO / "configs" / "raycast.yaml"])
    assert cfg.stages["align"].time_offset == "raycast" and cfg.stages["extrinsics"].boresight is True
    assert cfg.stages["extrinsics"].n_pairs == 8 and cfg.stages["align"].raycast_step_px == 8
