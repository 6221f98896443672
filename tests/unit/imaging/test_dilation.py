"""Conditional dilation (paper 3.4): small regions grow by 5 px, large ones stay."""

import numpy as np

from levee_inspect.imaging.dilation import conditional_dilate, pack, regions_from_labels, sizes_in_px, unpack


def test_small_region_grows_by_five_px_large_stays():
    labels = np.zeros((100, 100), dtype=np.int32)
    labels[10:14, 10:30] = 1  # 4 x 20: height < 10 -> dilated
    labels[50:70, 50:70] = 2  # 20 x 20: unchanged
    regs = regions_from_labels(labels)
    out = conditional_dilate(regs, labels.shape, min_size_px=10, dilate_px=5)
    small, big = out
    assert small.dilated and not big.dilated
    assert (small.w, small.h) == (30, 14)  # 20 + 2*5, 4 + 2*5
    full = small.full(labels.shape)
    assert full[5, 20] and not full[4, 20]  # 5 px above the top row, not 6
    assert big.area_px == 400


def test_dilation_clipped_at_frame_border_and_pack_roundtrip():
    labels = np.zeros((40, 40), dtype=np.int32)
    labels[0:3, 0:3] = 1
    out = conditional_dilate(regions_from_labels(labels), labels.shape, 10, 5)
    assert out[0].x == 0 and out[0].y == 0 and out[0].w == 8 and out[0].h == 8
    back = unpack(pack(out))
    assert len(back) == 1 and np.array_equal(back[0].mask, out[0].mask) and back[0].dilated


def test_thresholds_in_metres_follow_the_gsd():
    # the paper's 10 px / 5 px at 2.68 cm GSD; at 50 m (GSD 4.47 cm) the same ground size is 6 / 3 px
    assert sizes_in_px(0.0268, 10, 5, "m", 0.268, 0.134) == (10, 5)
    assert sizes_in_px(0.0447, 10, 5, "m", 0.268, 0.134) == (6, 3)
    assert sizes_in_px(0.0447, 10, 5, "px", 0.268, 0.134) == (10, 5)
