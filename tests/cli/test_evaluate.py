"""`levee-inspect evaluate RUN_DIR --truth TRUTH [--json]` end to end on a hand-made run and truth."""

from __future__ import annotations

import json

import cv2
import numpy as np
import pytest

from levee_inspect.cli import main
from levee_inspect.io.hazards import HazardArea, write_geojson

CRS = "EPSG:32652"
X0, Y0 = 352000.0, 3970000.0


def _ll(x, y):
    from pyproj import Transformer

    return Transformer.from_crs(CRS, "EPSG:4326", always_xy=True).transform(X0 + x, Y0 + y)


def _square(x0, y0, x1, y1):
    return [list(_ll(x, y)) for x, y in [(x0, y0), (x1, y0), (x1, y1), (x0, y1), (x0, y0)]]


@pytest.fixture()
def run_and_truth(tmp_path):
    truth = tmp_path / "flight" / "truth"
    (truth / "masks").mkdir(parents=True)
    feats = [
        {"type": "Feature", "properties": {"id": "h1", "class": "backflow", "is_hazard": True},
         "geometry": {"type": "Polygon", "coordinates": [_square(0, 0, 4, 4)]}},
        {"type": "Feature", "properties": {"id": "h2", "class": "leak", "is_hazard": True},
         "geometry": {"type": "Polygon", "coordinates": [_square(40, 0, 42, 2)]}},
        {"type": "Feature", "properties": {"id": "d1", "class": "puddle", "is_hazard": False},
         "geometry": {"type": "Polygon", "coordinates": [_square(80, 0, 84, 4)]}},
    ]
    (truth / "hazards.geojson").write_text(json.dumps({"type": "FeatureCollection", "features": feats}))
    run = tmp_path / "out" / "demo"
    (run / "masks").mkdir(parents=True)
    areas = []
    for rank, (x, y) in enumerate([(2.3, 2.0), (82.0, 2.0), (41.0, 2.9)], start=1):
        lon, lat = _ll(x, y)
        areas.append(HazardArea(rank=rank, area_id=str(rank), lon_deg=lon, lat_deg=lat, x_w=X0 + x, y_w=Y0 + y,
                                crs=CRS, urgency="high", frames=['frame<&>"ß_é'], best_frame='frame<&>"ß_é'))
    write_geojson(areas, run / "hazards.geojson")
    (run / "run.json").write_text(json.dumps(
        {"funnel": {"frames": 12, "frames_with_detections": 4, "detections": 5, "areas": 3}}))
    gt = np.zeros((16, 16), np.uint8)
    gt[4:8, 4:8] = 255
    cv2.imwrite(str(truth / "masks" / "f0.png"), gt)
    cv2.imwrite(str(run / "masks" / "f0.png"), np.roll(gt, 1, axis=1))
    return run, truth


def test_evaluate_json(run_and_truth, capsys, tmp_path):
    run, truth = run_and_truth
    main(["evaluate", str(run), "--truth", str(truth), "--json", "--out", str(tmp_path / "full.json")])
    out = capsys.readouterr().out.strip().splitlines()
    assert any(line.startswith("recall") for line in out)
    res = json.loads(out[-1])
    for key in ("recall", "precision", "f1", "n_areas", "n_truth_hazards", "matched_decoys", "geo_err_median_m",
                "geo_err_p95_m", "funnel", "mask_iou", "mask_pd", "mask_fa_e6"):
        assert key in res
    assert res["n_areas"] == 3 and res["n_truth_hazards"] == 2
    assert res["recall"] == 1.0
    assert res["precision"] == pytest.approx(2 / 3)
    assert res["f1"] == pytest.approx(0.8)
    assert res["matched_decoys"] == {"puddle": 1}
    # errors: 0.3 m (h1 centroid (2, 2)) and 1.9 m (h2 centroid (41, 1))
    assert res["geo_err_median_m"] == pytest.approx(1.1, abs=1e-3)
    assert res["geo_err_p95_m"] == pytest.approx(0.3 + 0.95 * 1.6, abs=1e-3)
    assert res["funnel"] == {"frames": 12, "frames_with_detections": 4, "detections": 5, "areas": 3}
    assert res["mask_iou"] == pytest.approx(12 / 20)  # 4x4 square shifted one column
    assert res["mask_pd"] == 1.0 and res["mask_fa_e6"] == 0.0
    full = json.loads((tmp_path / "full.json").read_text())
    assert len(full["matches"]) == 3


def test_evaluate_without_run_json_or_masks(run_and_truth, capsys):
    run, truth = run_and_truth
    (run / "run.json").unlink()
    for p in (run / "masks").iterdir():
        p.unlink()
    (run / "masks").rmdir()
    main(["evaluate", str(run), "--truth", str(truth), "--json"])
    out = capsys.readouterr().out.strip().splitlines()
    res = json.loads(out[-1])
    assert res["funnel"] is None and res["mask_iou"] is None
    assert any("funnel     n/a" in line for line in out)


def test_evaluate_errors_are_one_line(run_and_truth, capsys, tmp_path):
    run, truth = run_and_truth
    with pytest.raises(SystemExit) as e:
        main(["evaluate", str(tmp_path / "nope"), "--truth", str(truth)])
    assert e.value.code == 1
    err = capsys.readouterr().err.strip()
    assert err.startswith("error:") and "run folder not found" in err and len(err.splitlines()) == 1
    with pytest.raises(SystemExit) as e:
        main(["evaluate", str(run), "--truth", str(tmp_path / "no_truth")])
    assert e.value.code == 1
    assert "truth file not found" in capsys.readouterr().err
    with pytest.raises(SystemExit) as e:
        main(["evaluate", str(run), "--truth", str(truth), "--buffer-m", "-1"])
    assert e.value.code == 2
