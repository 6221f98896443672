"""The ingest stage's frame-table step, shared by the two layouts (a POS + trigger-log flight and a
DJI XMP flight: tests/unit/io/test_dji_xmp.py): the one-line error when no thermal frame is
usable, flight.json's layout and flight block, the frames and skips it hands on."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import pytest

from levee_inspect.errors import InputError
from levee_inspect.stages.ingest import Ingest, IngestConfig

REPO = Path(__file__).resolve().parents[2]


@pytest.fixture()
def pos_flight(tmp_path) -> Path:
    flight = tmp_path / "flight"
    shutil.copytree(REPO / "sample_data", flight, ignore=shutil.ignore_patterns("lidar", "truth"))
    return flight


def _run(flight: Path, out: Path) -> dict:
    out.mkdir(parents=True, exist_ok=True)
    return Ingest(IngestConfig()).run({"flight": flight}, out, {})


def test_pos_flight_writes_its_layout_and_flight_block(pos_flight, tmp_path):
    res = _run(pos_flight, tmp_path / "o")
    n = len(list((pos_flight / "thermal").iterdir()))
    assert res["summary"] == f"{n} of {n} thermal frames paired" and len(res["frames"]) == n
    assert set(res["frame_digests"]) == set(res["frames"]) and res["skipped"] == []
    info = json.loads((tmp_path / "o" / "flight.json").read_text())
    # the flight's own block (rig, CRS, files), the layout, and what the POS layout adds
    assert info["crs"] == "EPSG:32652" and info["thermal_cam"]["width"] == 640 and info["thermal_format"]
    assert len(info["trajectory_xy"]) > 10 and info["layout"] == "pos_triggers" and info["root"] == str(pos_flight.resolve())
    assert info["has_rgb"] is True and info["lidar_files"] == [] and info["pos_gaps"] == []
    assert info["pos_z_min_m"] <= info["pos_z_median_m"]
    assert "pos_rows_skipped" not in res["run_json"]["ingest"]


def test_a_garbled_pos_row_is_listed_after_the_frames_skipped(pos_flight, tmp_path):
    p = pos_flight / "pos" / "trajectory.csv"
    lines = p.read_text().splitlines()
    i = len(lines) // 2
    lines[i] = lines[i].split(",")[0] + ",5x.2,,"
    p.write_text("\n".join(lines) + "\n")
    (pos_flight / "rgb" / "RGB_0003.jpg").unlink()  # its trigger now names a missing file
    res = _run(pos_flight, tmp_path / "o")
    assert [s["camera"] for s in res["skipped"]][-1] == "pos"
    assert res["skipped"][-1]["reason"] == f"line {i + 1}: too few fields (row left out)"
    assert any("RGB_0003.jpg" in s["file"] for s in res["skipped"][:-1])
    assert [r["line"] for r in res["run_json"]["ingest"]["pos_rows_skipped"]] == [i + 1]


def test_no_usable_thermal_frame_is_one_line_naming_the_flight_and_the_reasons(pos_flight, tmp_path):
    t = pos_flight / "events" / "triggers.csv"
    lines = t.read_text().splitlines()
    t.write_text("\n".join([lines[0], *(x for x in lines[1:] if not x.startswith("thermal"))]) + "\n")
    with pytest.raises(InputError) as e:
        _run(pos_flight, tmp_path / "o")
    n = len(list((pos_flight / "thermal").iterdir())) + len(list((pos_flight / "rgb").iterdir()))
    msg = str(e.value)
    assert msg.startswith(f"{pos_flight}: no usable thermal frame ({n} file(s) skipped: ")
    assert "no trigger in events/triggers.csv" in msg and "\n" not in msg
    assert msg.endswith("(see the reasons; fix the POS/trigger files or the frames)")
    assert not (tmp_path / "o" / "frames.json").exists()
