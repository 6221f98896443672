"""dry_share: the views of a spot that the LiDAR saw dry weigh against its area (issue 14)."""

import math

from levee_inspect.geometry.areas import dry_share, merge_detections


def _det(cx, half, area_m2):
    ring = [[cx - half, -half], [cx + half, -half], [cx + half, half], [cx - half, half]]
    return {"center_w": [cx, 0.0, 10.0], "outline_w": ring, "area_m2": area_m2}


def test_a_spot_seen_dry_in_most_views_gets_a_high_share():
    kept = [_det(0.0, 0.15, 0.09)]  # a frame-edge fragment of a car, too small to judge
    dry = [_det(0.2, 1.0, 4.0), _det(0.1, 1.2, 5.76)]  # two whole views of it, both dry
    groups = merge_detections(kept, 0.5)
    (share,) = dry_share(kept, groups, dry, 0.5)
    assert math.isclose(share, 9.76 / 9.85)


def test_distant_dry_views_do_not_count_and_do_not_bridge_spots():
    kept = [_det(0.0, 0.5, 1.0), _det(4.0, 0.5, 1.0)]
    dry = [_det(2.0, 1.6, 10.0)]  # touches both spots (grown by 0.25 m each)
    groups = merge_detections(kept, 0.5)
    assert groups == [[0], [1]]  # the dry view was not used to merge
    shares = dry_share(kept, groups, dry, 0.5)
    assert [round(s, 4) for s in shares] == [round(10 / 11, 4)] * 2
    far = [_det(20.0, 0.5, 10.0)]
    assert dry_share(kept, groups, far, 0.5) == [0.0, 0.0]
    assert dry_share(kept, groups, [], 0.5) == [0.0, 0.0]
    assert dry_share([], [], dry, 0.5) == []


def test_a_seep_with_one_small_dry_fragment_keeps_a_low_share():
    kept = [_det(0.0, 2.0, 16.0), _det(0.3, 2.0, 16.0)]
    dry = [_det(1.5, 0.3, 0.29)]
    (share,) = dry_share(kept, merge_detections(kept, 0.5), dry, 0.5)
    assert share < 0.01
