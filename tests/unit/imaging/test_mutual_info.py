"""Mutual-information registration recovers a known shift + rotation between two modalities."""

import cv2
import numpy as np

from levee_inspect.imaging.mutual_info import correction, mi_align, nmi


def _scene(seed=0, h=256, w=320):
    rng = np.random.default_rng(seed)
    img = np.zeros((h + 80, w + 80), np.float32)
    for _ in range(40):  # blobs and bars: shared structure, different "materials"
        c = (int(rng.integers(0, w + 80)), int(rng.integers(0, h + 80)))
        cv2.circle(img, c, int(rng.integers(5, 25)), float(rng.uniform(0.2, 1.0)), -1)
        p2 = (int(rng.integers(0, w + 80)), int(rng.integers(0, h + 80)))
        cv2.line(img, c, p2, float(rng.uniform(0.2, 1.0)), int(rng.integers(2, 6)))
    return cv2.GaussianBlur(img, (0, 0), 1.5)


def test_nmi_is_highest_for_aligned_images():
    a = (_scene()[:256, :320] * 255).astype(np.uint8)
    valid = np.ones_like(a, bool)
    shifted = np.roll(a, 7, axis=1)
    assert nmi(a, a, valid) > nmi(a, shifted, valid) > 1.0


def test_mi_align_recovers_shift_and_rotation_across_a_modality_change():
    base = _scene(1)
    h, w = 256, 320
    # "thermal": the scene as is; "RGB": inverted, non-linear and noisy, seen through a known transform
    thermal = (base[:h, :w] * 255).astype(np.uint8)
    C_true = correction((6.0, -4.0, 0.8, 0.0), w, h)
    rgb_full = 255 - (np.sqrt(np.clip(base, 0, 1)) * 200 + 30)
    rgb_full += np.random.default_rng(2).normal(0, 6, rgb_full.shape)
    rgb_full = np.clip(rgb_full, 0, 255).astype(np.uint8)
    # rgb(C_true(p)) = thermal(p): warp the scene so that thermal px p lands at C_true p in the RGB
    rgb = cv2.warpPerspective(rgb_full, C_true, (w + 40, h + 40), flags=cv2.INTER_LINEAR)
    res = mi_align(thermal, rgb, np.eye(3), search_px=20, search_deg=1.5)
    assert res["ok"], res["reasons"]
    corners = np.array([[0, 0, 1], [w - 1, 0, 1], [w - 1, h - 1, 1], [0, h - 1, 1]], float).T
    a, b = res["H"] @ corners, C_true @ corners
    err = np.linalg.norm(a[:2] / a[2] - b[:2] / b[2], axis=0).mean()
    assert err < 1.0, (err, res["params"])
    assert res["nmi"] > res["nmi_prior"]
