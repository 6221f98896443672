"""Untrusted files: pickle checkpoints that carry code, YAML tags that build objects, paths that
try to leave the output folder, and text from files that must come out escaped."""

from __future__ import annotations

import html
import os
import pickle
import re
import xml.etree.ElementTree as ET
import zipfile
from pathlib import Path

import pytest
from faultkit import BASE_CFG, assert_one_line_error, noseg_args

MARK = "PWNED_MARKER"


class _Evil:
    """Unpickling this runs os.system: exactly what weights_only=True must refuse."""

    def __init__(self, marker: Path):
        self.marker = marker

    def __reduce__(self):
        return (os.system, (f"touch {self.marker}",))


def _evil_checkpoint(path: Path, marker: Path, fmt: str) -> Path:
    payload = {"state_dict": {}, "arch": {}, "train_config": {}, "metrics": {}, "normalisation": _Evil(marker)}
    if fmt == "torch":
        import torch

        torch.save(payload, path)
    else:  # a bare (legacy) pickle file named .pt
        with open(path, "wb") as fh:
            pickle.dump(payload, fh)
    return path


@pytest.mark.parametrize("fmt", ["torch", "pickle"])
def test_checkpoint_carrying_code_is_refused_through_segment_config(cli, flight, tmp_path, fmt):
    marker = tmp_path / MARK
    evil = _evil_checkpoint(tmp_path / "evil.pt", marker, fmt)
    args = ["run", flight, "-c", BASE_CFG, "--set", f"segment.weights={evil}", "--until", "segment",
            "--out", tmp_path / "out", "--cache-dir", tmp_path / "cache", "--no-progress"]
    res = cli(*args)
    line = assert_one_line_error(res, 1, "evil.pt", "refused", "weights_only")
    assert "re-export" in line  # says what to do
    assert not marker.exists(), "the pickle's code ran"


def test_yaml_python_tags_are_refused_in_config_flight_and_rig(cli, flight, tmp_path):
    marker = tmp_path / MARK
    tag = f'!!python/object/apply:os.system ["touch {marker}"]'
    cfg = tmp_path / "evil.yaml"
    cfg.write_text(f"segment:\n  weights: {tag}\n")
    res = cli("run", flight, "-c", BASE_CFG, "-c", cfg, "--out", tmp_path / "o", "--cache-dir", tmp_path / "c")
    assert_one_line_error(res, 2, "evil.yaml", "invalid YAML")
    # the pipeline file is YAML too
    pipe = tmp_path / "pipe.yaml"
    pipe.write_text(f"name: x\nstages: {tag}\n")
    res = cli("run", flight, "--pipeline", pipe, "--out", tmp_path / "o", "--cache-dir", tmp_path / "c")
    assert_one_line_error(res, 2, "pipe.yaml", "invalid YAML")
    # flight.yaml
    fy = flight / "flight.yaml"
    good = fy.read_text()
    fy.write_text(good + f"notes: {tag}\n")
    res = cli(*noseg_args(flight, tmp_path / "o", tmp_path / "c", until="ingest"))
    assert_one_line_error(res, 2, "flight.yaml", "invalid YAML")
    # a rig file named by flight.yaml
    rig = flight / "evil_rig.yaml"
    rig.write_text(f"thermal: {tag}\n")
    fy.write_text(good.replace("rig: aa450_vuepro", "rig: evil_rig.yaml"))
    res = cli(*noseg_args(flight, tmp_path / "o", tmp_path / "c", until="ingest"))
    assert_one_line_error(res, 2, "evil_rig.yaml", "invalid YAML")
    # --set values are YAML scalars: a tag is kept as plain text, never constructed
    res = cli("config", "-c", BASE_CFG, "--set", f"export.title={tag}")
    assert res.code == 0, res
    assert not marker.exists()


def test_outputs_stay_inside_out_and_cache(cli, flight, tmp_path):
    """Everything a run writes lies under --out or --cache-dir, even with hostile names in the flight."""
    th = flight / "thermal"
    (th / "TIR_0001.tif").rename(th / "..TIR_0001.tif")
    trig = flight / "events" / "triggers.csv"
    trig.write_text(trig.read_text().replace("TIR_0001.tif", "..TIR_0001.tif"))
    work = tmp_path / "work"
    work.mkdir()
    before = {p for p in tmp_path.rglob("*")}
    out, cache = work / "out", work / "cache"
    res = cli(*noseg_args(flight, out, cache, until="align"))
    assert res.code == 0, res
    new = {p for p in tmp_path.rglob("*")} - before
    assert new, "nothing written"
    outside = [p for p in new if not (p == work or out in p.parents or p == out or cache in p.parents
                                      or p == cache)]
    assert not outside, outside


def test_chip_names_from_hostile_ids_stay_in_chips(tmp_path):
    """Area ids and frame names reach file names only through chip_filenames: no ../ escape."""
    import numpy as np

    from levee_inspect.io.hazards import HazardArea
    from levee_inspect.io.outputs import write_outputs

    chip = np.full((16, 16, 3), 80, np.uint8)
    a = HazardArea(rank=1, area_id="../../../escaped", lon_deg=126.95, lat_deg=45.85, avg_intensity=4.0,
                   frames=["../../x"], best_frame="../../x", chips={"thermal": chip, "rgb": chip, "lidar": chip})
    out = tmp_path / "out"
    write_outputs([a], out, "t")
    written = [p for p in tmp_path.rglob("*") if p.is_file()]
    assert written and all(out in p.parents for p in written), written
    assert not (tmp_path / "escaped").exists() and not list(tmp_path.glob("*escaped*"))


HOSTILE_FLIGHT = 'Levée <b>&"Ölfeld"</b>'


def test_text_from_files_is_escaped_in_kml_and_html(tmp_path):
    """The flight folder's name and frame names (text from files) with XML specials and non-ASCII
    letters: escaped in the HTML and the KML, intact once parsed."""
    import numpy as np

    from levee_inspect.io.hazards import HazardArea
    from levee_inspect.io.outputs import write_outputs

    stem = "TIR_<0007>&'é'"
    chip = np.full((16, 16, 3), 80, np.uint8)
    a = HazardArea(rank=1, area_id="a0001", lon_deg=126.95, lat_deg=45.85, avg_intensity=4.0,
                   frames=[stem], best_frame=stem, chips={"thermal": chip})
    out = tmp_path / "out"
    write_outputs([a], out, f"Flight {HOSTILE_FLIGHT}", overview={"flight": HOSTILE_FLIGHT, "crs": "EPSG:32652",
                                                                   "skipped": [{"file": f"thermal/{stem}.tif",
                                                                                "reason": "<script>x</script>"}]})
    page = (out / "report.html").read_text(encoding="utf-8")
    assert "<b>&" not in page and "<script>x" not in page
    assert html.escape(HOSTILE_FLIGHT, quote=True) in page
    kml = (out / "hazards.kml").read_text(encoding="utf-8")
    assert "<b>" not in kml and "Levée" in kml and "Ölfeld" in kml
    root = ET.fromstring(kml.encode("utf-8"))
    ns = {"k": "http://www.opengis.net/kml/2.2"}
    assert root.find("k:Document/k:name", ns).text == f"Flight {HOSTILE_FLIGHT}"
    data = {d.get("name"): d.find("k:value", ns).text for d in root.iter("{%s}Data" % ns["k"])}
    assert data["best_frame"] == stem
    with zipfile.ZipFile(out / "hazards.kmz") as z:
        doc = z.read("doc.kml").decode("utf-8")
    assert ET.fromstring(doc.encode()).find("k:Document/k:name", ns).text == f"Flight {HOSTILE_FLIGHT}"
    assert not re.search(r"<b>|<script>", doc)


def test_hostile_file_names_through_the_full_pipeline(cli, flight, tmp_path):
    """File names with XML specials and non-ASCII letters, end to end: escaped and intact in the KML.
    Then a symlink planted in --out cannot redirect a deliverable."""
    from faultkit import full_args, need_weights

    need_weights()
    th = flight / "thermal"
    trig = flight / "events" / "triggers.csv"
    text = trig.read_text()
    names = {}
    hostile_stems = ["TIR_&<0000>", "TIR_\"é\"'0001'", "Ölfeld_0002", "Dämm&Deich<3>", "堤防_0004"]
    for k, new in enumerate(hostile_stems):
        old = f"TIR_000{k}.tif"
        (th / old).rename(th / f"{new}.tif")
        text = text.replace(old, f"{new}.tif")
        names[new] = old
    trig.write_text(text)
    hostile = flight.parent / HOSTILE_FLIGHT.replace("/", "_")
    flight.rename(hostile)
    out = tmp_path / "out"
    res = cli(*full_args(hostile, out, tmp_path / "cache"))
    assert res.code == 0, res
    kml = (out / "hazards.kml").read_text(encoding="utf-8")
    root = ET.fromstring(kml.encode("utf-8"))  # well-formed whatever the names
    ns = {"k": "http://www.opengis.net/kml/2.2"}
    data = [{d.get("name"): d.find("k:value", ns).text or "" for d in pm.iter("{%s}Data" % ns["k"])}
            for pm in root.iter("{%s}Placemark" % ns["k"])]
    stems = set(names)
    areas = [d for d in data if "best_frame" in d]
    for d in areas:
        assert d["best_frame"] in stems, d  # every frame has a hostile name: parsed back intact
        assert set(d["frames"].split(";")) <= stems, d
    if areas:
        assert html.escape(areas[0]["best_frame"], quote=False) in kml  # escaped in the file
    for new in names:
        assert (out / "masks" / f"{new}.png").is_file()  # names intact on disk too
        if any(c in new for c in "<>&"):
            assert new not in kml  # only in escaped form in the file
    page = (out / "report.html").read_text(encoding="utf-8")
    assert "<b>&" not in page and html.escape(hostile.name, quote=True) in page

    # a link planted in --out (hazards.csv -> a file elsewhere) is refused, not written through;
    # the rerun is all cache hits, so only delivery is exercised
    victim = tmp_path / "elsewhere.txt"
    victim.write_text("keep me")
    out2 = tmp_path / "out2"
    out2.mkdir()
    (out2 / "hazards.csv").symlink_to(victim)
    res = cli(*full_args(hostile, out2, tmp_path / "cache"))
    assert_one_line_error(res, 1, "refusing to write outside the output folder", "hazards.csv")
    assert victim.read_text() == "keep me"

