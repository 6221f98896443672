"""LAS/LAZ reading: tiny files built with laspy here, and every file in ../shared/datasets/lidar_las_samples."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from ingest_helpers import datasets_or_skip

from levee_inspect.errors import FrameSkip, InputError
from levee_inspect.io.lidar import intensity_full_scale, iter_lidar_chunks, lidar_bounds, lidar_file_info


def write_las(
    path: Path,
    n: int = 1000,
    crs: str | None = "EPSG:32652",
    intensity=None,
    seed: int = 0,
    x0: float = 500_000.0,
    y0: float = 4_000_000.0,
) -> Path:
    import laspy
    from pyproj import CRS

    rng = np.random.default_rng(seed)
    hdr = laspy.LasHeader(point_format=6, version="1.4")
    hdr.scales = np.array([0.001, 0.001, 0.001])
    hdr.offsets = np.array([x0, y0, 0.0])
    if crs is not None:
        hdr.add_crs(CRS.from_user_input(crs))
    las = laspy.LasData(hdr)
    las.x = x0 + rng.uniform(0, 20, n)
    las.y = y0 + rng.uniform(0, 10, n)
    las.z = 10 + rng.uniform(0, 1, n)
    las.intensity = (rng.integers(0, 256, n) if intensity is None else np.broadcast_to(intensity, n)).astype(
        np.uint16
    )
    las.classification = np.where(np.arange(n) % 3 == 0, 2, 1).astype(np.uint8)
    las.gps_time = 1000.0 + np.arange(n) * 1e-3
    las.write(str(path))
    return path


def test_full_scale_detection():
    assert [intensity_full_scale(v) for v in (0, 200, 255, 256, 1000, 1023, 2438, 4096, 62657)] == [
        255,
        255,
        255,
        1023,
        1023,
        1023,
        4095,
        65535,
        65535,
    ]


def test_tiny_las_info_and_chunks(tmp_path):
    p = write_las(tmp_path / "a.las", n=2500)
    info = lidar_file_info(p)
    assert info["n_points"] == 2500 and info["crs_epsg"] == 32652
    assert info["intensity_full_scale"] == 255 and info["classes"] == {1: 1666, 2: 834}
    chunks = list(iter_lidar_chunks([p], chunk_points=1000))
    assert [len(c) for c in chunks] == [1000, 1000, 500]
    inten = np.concatenate([c.intensity_raw for c in chunks])
    norm = np.concatenate([c.intensity_norm for c in chunks])
    assert inten.dtype == np.uint16 and norm.dtype == np.float32
    np.testing.assert_allclose(norm, inten / 255.0, rtol=1e-6)
    x = np.concatenate([c.x for c in chunks])
    assert x.min() >= 500_000.0 and x.max() <= 500_020.0
    assert np.isfinite(np.concatenate([c.gps_time for c in chunks])).all()


def test_16bit_scaled_intensity(tmp_path):
    # a 10-bit sensor scaled to 16 bits: values are multiples of 64 up to 65472
    vals = (np.arange(1000) % 1024 * 64).astype(np.uint16)
    p = write_las(tmp_path / "b.las", n=1000, intensity=vals)
    (c,) = list(iter_lidar_chunks([p]))
    assert c.intensity_norm.max() == pytest.approx(999 * 64 / 65535, rel=1e-6)
    assert c.intensity_raw.max() == 999 * 64  # the raw value is kept


def test_reprojection_to_flight_crs(tmp_path):
    p = write_las(tmp_path / "c.las", n=200, crs="EPSG:32652")
    (c,) = list(iter_lidar_chunks([p], target_crs="EPSG:5186"))  # Korea 2000 / Central Belt
    from pyproj import Transformer

    (c0,) = list(iter_lidar_chunks([p]))
    ex, ey = Transformer.from_crs("EPSG:32652", "EPSG:5186", always_xy=True).transform(c0.x, c0.y)
    np.testing.assert_allclose(c.x, ex, atol=1e-6)
    np.testing.assert_allclose(c.y, ey, atol=1e-6)
    b = lidar_bounds([p], target_crs="EPSG:5186")
    assert b[0] <= c.x.min() + 1e-6 and b[2] >= c.x.max() - 1e-6


def test_missing_crs(tmp_path):
    p = write_las(tmp_path / "nocrs.las", n=100, crs=None)
    assert lidar_file_info(p)["crs"] is None
    with pytest.raises(InputError) as ei:
        list(iter_lidar_chunks([p], target_crs="EPSG:32652"))
    assert "nocrs.las" in str(ei.value) and "no CRS" in str(ei.value)
    (c,) = list(iter_lidar_chunks([p], crs_override="EPSG:32652", target_crs="EPSG:32652"))
    assert len(c) == 100


def test_las_without_intensity(tmp_path):
    bad = write_las(tmp_path / "dark.las", n=100, intensity=0)
    good = write_las(tmp_path / "ok.las", n=50, seed=3)
    with pytest.raises(FrameSkip, match=r"dark\.las.*without intensity"):
        list(iter_lidar_chunks([bad]))
    skipped: list = []
    chunks = list(iter_lidar_chunks([bad, good], skipped=skipped))
    assert sum(len(c) for c in chunks) == 50
    assert len(skipped) == 1 and skipped[0]["file"].endswith("dark.las")


def test_corrupt_and_empty_las(tmp_path):
    z = tmp_path / "zero.laz"
    z.write_bytes(b"")
    with pytest.raises(FrameSkip, match="zero.laz"):
        lidar_file_info(z)
    j = tmp_path / "junk.las"
    j.write_bytes(b"LASF" + b"\x00" * 50)
    with pytest.raises(FrameSkip, match="junk.las"):
        lidar_file_info(j)


# --- the real files -----------------------------------------------------------------------------
EXPECTED = {
    # file: (points, intensity min, max, classes, epsg or None)
    "lidR/Topography.laz": (73403, 51, 2438, {1: 61347, 2: 8159, 9: 3897}, 2949),
    "derived_uncompressed/Topography.las": (73403, 51, 2438, {1: 61347, 2: 8159, 9: 3897}, 2949),
    "pdal/mvk-thin.las": (6280, 0, 255, {1: 129, 2: 1693, 4: 141, 5: 578, 9: 37, 12: 3702}, 26995),
    "lidR/Megaplot.laz": (81590, 0, 580, {1: 74201, 2: 7389}, 26917),
    "lidR/MixedConifer.laz": (37657, 0, 221, {1: 31832, 2: 5820, 11: 5}, 26912),
    "pdal/sample_c.las": (
        14408,
        103,
        2687,
        {2: 1368, 3: 93, 4: 29, 5: 7, 6: 12525, 11: 2, 14: 45, 31: 339},
        None,
    ),
    "pdal/autzen_trim.laz": (110000, 0, 254, {1: 83893, 2: 26107}, "wkt"),
    "pdal/autzen-thin.las": (10653, 0, 254, {1: 7934, 2: 2719}, None),
    "pdal/4_6_crop.las": (23875, 1, 84, {1: 14872, 2: 9003}, 2903),
    "pdal/warsaw_small.las": (3000, 67, 62657, {0: 433, 2: 1381, 3: 257, 4: 27, 5: 902}, None),
    "laspy/file_with_both_wkt_and_geotiff_vlrs.las": (
        25408,
        996,
        57345,
        {2: 9808, 3: 158, 4: 724, 5: 10956, 6: 3737, 7: 25},
        6880,
    ),
    "laspy/simple.las": (1065, 0, 254, {1: 789, 2: 276}, None),
    "laspy/vegetation_1_3.las": (10683, 0, 37522, {11: 10683}, None),
    "laspy/plane.laz": (28185, 2816, 37888, {0: 28185}, None),
}


@pytest.mark.shared
def test_every_sample_file_reads():
    root = datasets_or_skip("lidar_las_samples")
    files = sorted(str(p.relative_to(root)) for p in root.rglob("*.la[sz]"))
    assert files == sorted(EXPECTED)
    for name, (n, imin, imax, classes, epsg) in EXPECTED.items():
        info = lidar_file_info(root / name)
        assert info["n_points"] == n, name
        assert (info["intensity_min"], info["intensity_max"]) == (imin, imax), name
        assert info["classes"] == classes, name
        if epsg == "wkt":
            assert info["crs"] is not None and "Lambert" in info["crs_wkt"], name
        elif epsg is None:
            assert info["crs"] is None, name
        else:
            assert info["crs_epsg"] == epsg, name
        # chunked reading gives every point, normalised into 0..1
        crs_override = None if info["crs"] else "EPSG:32652"
        total, nmax = 0, 0.0
        for c in iter_lidar_chunks([root / name], chunk_points=20_000, crs_override=crs_override):
            total += len(c)
            nmax = max(nmax, float(c.intensity_norm.max()))
        assert total == n and 0.0 < nmax <= 1.0, name


@pytest.mark.shared
def test_topography_water_vs_ground_and_voids():
    """Numbers reported in docs/ingest.md: class 9 (water) intensity against ground, voids."""
    from levee_inspect.geometry.rasters import fill_sampling_gaps, rasterize_lidar

    root = datasets_or_skip("lidar_las_samples")
    p = root / "lidR/Topography.laz"
    inten, cls = [], []
    for c in iter_lidar_chunks([p]):
        inten.append(c.intensity_raw)
        cls.append(c.classification)
    inten = np.concatenate(inten).astype(float)
    cls = np.concatenate(cls)
    water, ground = np.median(inten[cls == 9]), np.median(inten[cls == 2])
    assert water == pytest.approx(1255, abs=1) and ground == pytest.approx(1293, abs=1)
    # water returns are barely darker than ground here (median 1255 vs 1293: -3 %)
    assert 0.9 < water / ground < 1.0
    info = lidar_file_info(p)
    xmin, ymin, _, xmax, ymax, _ = info["bounds"]
    from scipy import ndimage

    shares = {}
    for cell in (1.0, 2.0):
        r = rasterize_lidar(iter_lidar_chunks([p]), (xmin, ymin, xmax, ymax), cell)
        assert r.n_points == 73403
        _, void = fill_sampling_gaps(r.intensity_mean, r.count)
        w = r.water_count.values > 0
        lake = ndimage.binary_fill_holes(ndimage.binary_closing(w, iterations=max(1, int(3 / cell))) | w)
        shares[cell] = (
            r.void_fraction(),
            float(void.mean()),
            float(void[lake].mean()),
            float(void[~lake].mean()),
        )
    # measured (docs/ingest.md): 1 m cells: 45.6 % empty, 16.5 % true voids after the sampling-gap
    # fill, 1.3 % inside the lake against 17.4 % elsewhere: this lake returned points, so
    # here voids are not where the water is.
    raw1, void1, lake1, rest1 = shares[1.0]
    assert raw1 == pytest.approx(0.456, abs=0.01) and void1 == pytest.approx(0.165, abs=0.01)
    assert lake1 < 0.05 and rest1 > 0.15
    assert shares[2.0][0] < raw1  # coarser cells: fewer empty cells
