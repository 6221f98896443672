import numpy as np

from levee_inspect.imaging.regions import label_regions


def test_diagonal_pixels_join_eight_connected():
    m = np.zeros((5, 5), bool)
    m[0, 0] = m[1, 1] = m[2, 2] = True  # only diagonal contact
    m[4, 4] = True
    regions, labels = label_regions(m)
    assert len(regions) == 2
    assert labels[0, 0] == labels[2, 2] != labels[4, 4]
    big = max(regions, key=lambda r: r.area_px)
    assert big.area_px == 3 and big.bbox == (0, 0, 3, 3) and big.centroid == (1.0, 1.0)


def test_region_stats_and_empty():
    m = np.zeros((10, 20), np.uint8)
    m[2:5, 10:18] = 255
    regions, labels = label_regions(m)
    assert labels.dtype == np.int32 and labels.shape == (10, 20)
    (r,) = regions
    assert r.label == 1 and r.area_px == 24 and r.bbox == (10, 2, 8, 3)
    assert r.centroid == (13.5, 3.0)
    regions, labels = label_regions(np.zeros((4, 4), bool))
    assert regions == [] and not labels.any()
