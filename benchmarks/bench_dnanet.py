"""DNA-Net CPU inference benchmark: seconds per 640x512 frame, naive fp32 vs the optimised runner,
and held-out IoU of bf16 against fp32.

    .venv/bin/python benchmarks/bench_dnanet.py --weights levee_inspect/models/weights/dnanet_sim.pt \
        --data /tmp/simdata --threads 2 --frames 8 [--weights2 OTHER.pt] [--max-images 80]

naive     : the model as built (contiguous NCHW), torch.no_grad, fp32, one frame at a time.
optimised : models.infer.SegmentRunner: channels_last, inference_mode, batch 4, fp32 and bf16 autocast.
Both run the checkpoint's input_scale (the model's own input resolution). The last line is JSON.
The machine is shared: the 1-minute load average is recorded next to the timings.
"""

from __future__ import annotations

import argparse
import json
import os
import time

import numpy as np


def _frames(n: int, data: str | None) -> list[np.ndarray]:
    if data:
        from levee_inspect.training.seg_data import SegDataset

        ds = SegDataset(data, role="test")
        return [ds.load(i % len(ds))[0] for i in range(n)]
    rng = np.random.default_rng(0)
    return [rng.integers(0, 256, (512, 640), dtype=np.uint8) for _ in range(n)]


def _time_naive(ckpt: dict, frames: list[np.ndarray]) -> float:
    import cv2
    import torch

    from levee_inspect.models.dnanet import build_from_arch, normalise

    model = build_from_arch(ckpt["arch"])
    model.load_state_dict(ckpt["state_dict"])
    model.eval()
    norm = ckpt["normalisation"]
    s = float(norm.get("input_scale", 1.0))

    def run(img):
        h, w = img.shape
        x = cv2.resize(img, (round(w * s), round(h * s)), interpolation=cv2.INTER_AREA) if s != 1 else img
        with torch.no_grad():
            p = torch.sigmoid(model(normalise(x, norm))[-1])[0, 0].numpy()
        return cv2.resize(p, (w, h)) if s != 1 else p

    run(frames[0])  # warm-up (oneDNN primitive creation)
    t0 = time.perf_counter()
    for f in frames:
        run(f)
    return (time.perf_counter() - t0) / len(frames)


def _time_runner(ckpt: dict, frames: list[np.ndarray], bf16: bool, batch: int) -> float:
    from levee_inspect.models.infer import SegmentRunner

    r = SegmentRunner(ckpt, bf16=bf16, batch=batch)
    r.predict(frames[:batch])
    t0 = time.perf_counter()
    r.predict(frames)
    return (time.perf_counter() - t0) / len(frames)


def _heldout(ckpt: dict, data: str, max_images: int | None) -> dict:
    from levee_inspect.models.infer import SegmentRunner
    from levee_inspect.training.metrics import SegMetrics
    from levee_inspect.training.seg_data import SegDataset

    ds = SegDataset(data, role="test")
    n = len(ds) if max_images is None else min(len(ds), max_images)
    out = {}
    runners = {"fp32": SegmentRunner(ckpt, bf16=False, batch=4), "bf16": SegmentRunner(ckpt, bf16=True, batch=4)}
    mets = {k: SegMetrics() for k in runners}
    for i in range(n):
        img, mask = ds.load(i)
        for k, r in runners.items():
            mets[k].update(r.predict([img])[0] > 0.5, mask)
    for k, m in mets.items():
        out[k] = m.result()
    out["iou_drop_points"] = 100 * (out["fp32"]["iou"] - out["bf16"]["iou"])
    return out


def bench(weights: str, data: str | None, frames_n: int, max_images: int | None, batch: int) -> dict:
    from levee_inspect.models.weights_io import load_checkpoint

    ckpt = load_checkpoint(weights)
    frames = _frames(frames_n, data)
    res = {
        "weights": weights,
        "arch": ckpt["arch"],
        "input_scale": float(ckpt["normalisation"].get("input_scale", 1.0)),
        "params": int(sum(v.numel() for v in ckpt["state_dict"].values() if v.dtype.is_floating_point)),
        "load_avg_1m_before": os.getloadavg()[0],
        "s_per_frame_naive_fp32": _time_naive(ckpt, frames),
        "s_per_frame_opt_fp32": _time_runner(ckpt, frames, bf16=False, batch=batch),
        "s_per_frame_opt_bf16": _time_runner(ckpt, frames, bf16=True, batch=batch),
        "load_avg_1m_after": os.getloadavg()[0],
    }
    if data:
        res["heldout"] = _heldout(ckpt, data, max_images)
    return res


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--weights", default="levee_inspect/models/weights/dnanet_sim.pt")
    ap.add_argument("--weights2", default=None, help="a second variant to measure the same way")
    ap.add_argument("--data", default=None, help="dataset root with a test split (else random frames, no IoU)")
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--frames", type=int, default=8)
    ap.add_argument("--batch", type=int, default=4)
    ap.add_argument("--max-images", type=int, default=None)
    a = ap.parse_args()
    import torch

    torch.set_num_threads(a.threads)
    out = {"threads": a.threads, "variants": []}
    for w in [a.weights] + ([a.weights2] if a.weights2 else []):
        r = bench(w, a.data, a.frames, a.max_images, a.batch)
        print(f"{w}: naive fp32 {r['s_per_frame_naive_fp32']:.3f} s/frame, optimised fp32 "
              f"{r['s_per_frame_opt_fp32']:.3f}, bf16 {r['s_per_frame_opt_bf16']:.3f} (load {r['load_avg_1m_before']:.1f})")
        if "heldout" in r:
            h = r["heldout"]
            print(f"  held-out IoU fp32 {100 * h['fp32']['iou']:.2f} bf16 {100 * h['bf16']['iou']:.2f} "
                  f"(drop {h['iou_drop_points']:.2f} points), Pd fp32 {100 * h['fp32']['pd']:.2f} bf16 {100 * h['bf16']['pd']:.2f}")
        out["variants"].append(r)
    print(json.dumps(out))


if __name__ == "__main__":
    main()
