"""synth-dataset: layout, masks, aligned pairs, determinism, speed."""

from __future__ import annotations

import csv
import hashlib

import cv2
import numpy as np
import tifffile


def test_dataset_layout_and_determinism(tmp_path):
    from levee_inspect.synth.dataset import write_dataset

    res = write_dataset(tmp_path / "a", 5, seed=3)
    write_dataset(tmp_path / "b", 5, seed=3)
    a, b = tmp_path / "a", tmp_path / "b"
    ids = sorted(p.stem for p in (a / "images").glob("*.tif"))
    assert len(ids) == 5 and res["n"] == 5
    train = (a / "split" / "train.txt").read_text().split()
    test = (a / "split" / "test.txt").read_text().split()
    assert sorted(train + test) == ids and len(test) == 1 and not set(train) & set(test)
    rows = list(csv.DictReader(open(a / "samples.csv")))
    assert {r["polarity"] for r in rows} <= {"cold", "warm"} and all(
        (r["season"] == "winter") == (r["polarity"] == "warm") for r in rows)
    assert all(float(r["netd_mk"]) > 0 and r["sim_version"] == "2" for r in rows)
    assert "Target definition" in (a / "README.md").read_text()
    assert (a / "objects.csv").read_bytes() == (b / "objects.csv").read_bytes()
    for sid in ids:
        t = tifffile.imread(a / "images" / f"{sid}.tif")
        assert t.dtype == np.uint16 and t.shape == (512, 640)
        m = cv2.imread(str(a / "masks" / f"{sid}.png"), cv2.IMREAD_UNCHANGED)
        ig = cv2.imread(str(a / "ignore" / f"{sid}.png"), cv2.IMREAD_UNCHANGED)
        h = cv2.imread(str(a / "hazard_masks" / f"{sid}.png"), cv2.IMREAD_UNCHANGED)
        assert m.dtype == np.uint8 and set(np.unique(m)) <= {0, 255} and set(np.unique(h)) <= {0, 255}
        assert set(np.unique(ig)) <= {0, 255} and not np.any((m > 0) & (ig > 0))  # a pixel is one or the other
        # every visible hazard pixel is a target or ignored (never background), up to its soft 1 px edge
        loose = cv2.dilate(((m > 0) | (ig > 0)).astype(np.uint8), np.ones((3, 3), np.uint8)) > 0
        assert not np.any((h > 0) & ~loose)
        rgb = cv2.imread(str(a / "pairs" / "rgb" / f"{sid}.jpg"))
        assert rgb.shape == (512, 640, 3)
        assert (a / "pairs" / "thermal" / f"{sid}.tif").read_bytes() == (a / "images" / f"{sid}.tif").read_bytes()
        for sub in ("images", "masks", "ignore", "hazard_masks"):
            ext = "tif" if sub == "images" else "png"
            pa, pb = a / sub / f"{sid}.{ext}", b / sub / f"{sid}.{ext}"
            assert hashlib.sha256(pa.read_bytes()).digest() == hashlib.sha256(pb.read_bytes()).digest()


def test_pairs_are_pixel_aligned(tmp_path, summer_day_samples):
    """The RGB of a pair is rendered through the thermal camera: an object edge sits on the same pixels."""
    found = 0
    for i, (temp_c, _haz, _target, _ignore, bgr, _info) in summer_day_samples(7, 12):
        g = cv2.cvtColor(bgr, cv2.COLOR_BGR2GRAY).astype(np.float32)
        tt = temp_c.astype(np.float32)
        # cross-correlate gradient magnitudes: the best shift must be (0, 0)
        ga = cv2.GaussianBlur(np.hypot(*np.gradient(g)), (0, 0), 2)
        gb = cv2.GaussianBlur(np.hypot(*np.gradient(tt)), (0, 0), 2)
        best, arg = -np.inf, None
        for dy in range(-4, 5, 2):
            for dx in range(-4, 5, 2):
                c = np.corrcoef(np.roll(ga, (dy, dx), axis=(0, 1))[20:-20, 20:-20].ravel(), gb[20:-20, 20:-20].ravel())[0, 1]
                if c > best:
                    best, arg = c, (dy, dx)
        if best > 0.2:
            assert arg == (0, 0), (i, arg, best)
            found += 1
        if found >= 2:
            break
    assert found >= 1


def test_winter_decoy_frames_are_appended_hazard_free_and_leave_the_mixed_ones_as_they_were(tmp_path):
    from levee_inspect.synth.dataset import write_dataset

    write_dataset(tmp_path / "m", 3, seed=5, pairs=False)
    res = write_dataset(tmp_path / "d", 3, seed=5, pairs=False, winter_decoys=4)
    m, d = tmp_path / "m", tmp_path / "d"
    assert res["n"] == 7
    rows = list(csv.DictReader(open(d / "samples.csv")))
    assert [r["profile"] for r in rows] == ["mixed"] * 3 + ["winter_decoys"] * 4
    for sid in ("000000", "000001", "000002"):  # the mixed frames and their split do not move
        assert (m / "images" / f"{sid}.tif").read_bytes() == (d / "images" / f"{sid}.tif").read_bytes()
        assert (m / "masks" / f"{sid}.png").read_bytes() == (d / "masks" / f"{sid}.png").read_bytes()
    assert set((m / "split" / "test.txt").read_text().split()) <= set((d / "split" / "test.txt").read_text().split())
    ids = sorted((d / "split" / "train.txt").read_text().split() + (d / "split" / "test.txt").read_text().split())
    assert ids == [f"{i:06d}" for i in range(7)]
    objs = list(csv.DictReader(open(d / "objects.csv")))
    for r in rows[3:]:
        assert r["season"] == "winter" and r["polarity"] == "warm" and int(r["n_hazard_px"]) == 0
        assert 20.0 <= float(r["altitude_m"]) <= 35.0
        h = cv2.imread(str(d / "hazard_masks" / f"{r['id']}.png"), cv2.IMREAD_UNCHANGED)
        assert not h.any()
        assert not any(o["is_hazard"] == "True" for o in objs if o["id"] == r["id"])
    assert "--winter-decoys 4" in (d / "README.md").read_text()
