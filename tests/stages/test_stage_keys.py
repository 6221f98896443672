"""Every stage of the multilevel pipeline: its cache key is stable across reruns, changes
with its own config, does not change with another stage's config, and ignores runtime
settings (executor, workers, device, paths)."""

from pathlib import Path

import pytest

from levee_inspect.config import resolve_config, sha256_json
from levee_inspect.pipeline import load_pipeline, resolve_pipeline_path
from levee_inspect.runner import Runner, RunSettings

REPO = Path(__file__).resolve().parents[2]
CHANGE = {
    "ingest": "max_pair_dt_s=0.5",
    "lidar": "returns_per_cell=12",
    "extrinsics": "ratio=0.8",
    "polarity": "min_tail_excess=0.2",
    "enhance": "low_pct=1.0",
    "segment": "threshold=0.4",
    "align": "time_offset=eq4",
    "dilate": "dilate_px=6",
    "rank": "rule=paper",
    "locate": "merge_m=1.0",
    "ortho": "gsd_factor=2.0",
    "plume": "k_sigma=4.0",
    "export": "chip_px=128",
}


def _doc(sets=(), **settings):
    pipe = load_pipeline(resolve_pipeline_path("multilevel"))
    cfg = resolve_config(pipe.config_classes(), [REPO / "configs" / "base.yaml"], list(sets))
    st = RunSettings(cache_dir=settings.pop("cache_dir", Path("/tmp/none-a")), **settings)
    r = Runner(pipe, cfg, REPO / "sample_data", st)
    return {sid: sha256_json(r.planner.base_doc(sid)) for sid in pipe.order}


def test_every_stage_has_a_change_case():
    pipe = load_pipeline(resolve_pipeline_path("multilevel"))
    assert set(pipe.order) == set(CHANGE)


@pytest.mark.parametrize("sid", sorted(CHANGE))
def test_stage_key_stable_changes_with_own_config_and_ignores_runtime(sid):
    a = _doc()
    assert a == _doc()  # stable
    changed = _doc([f"{sid}.{CHANGE[sid]}"])
    assert changed[sid] != a[sid]
    assert all(changed[o] == a[o] for o in a if o != sid)  # only this stage's own slice enters its key
    rt = _doc(executor="dask", workers=7, device="cuda:1", out_dir=Path("/x/y"), cache_dir=Path("/tmp/other"),
              progress=False, debug=True)
    assert rt == a
