"""DNA-Net training-throughput benchmark: images per second of forward + backward + optimiser step.

    .venv/bin/python benchmarks/bench_train.py [--rounds 2] [--steps 2] [--compile] [--quick]

Every variant trains the same way as levee_inspect.training.train_seg (Soft-IoU over the deep-supervision
outputs, Adagrad) on random inputs of its resolution; variants are timed round-robin (round r of every
variant before round r + 1 of any), so a change of load on this shared machine hits them alike. The figure
is the median over rounds of images / second; the 1-minute load average is recorded. The data loader is
timed alone (training.seg_data: batches of the whole-frame 640x512 radiometric layout at input_scale 0.25)
against what the trainer did before (per-sample percentile enhancement of the float frame). The last line
is JSON.

baseline  = today's trainer on the shipped variant (widths 8..128, ResNet-10, 5 levels) at its training
            resolution with whole-frame context (input_scale 0.5: 320x256), fp32, channels_last, 2 threads,
            batch 4. Every lever changes one thing from the baseline, then "combined" stacks the kept ones.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import tempfile
import time

import numpy as np

SHIPPED = {"nb_filter": [8, 16, 32, 64, 128], "num_blocks": [1, 1, 1, 1]}
FOUR = {"nb_filter": [8, 16, 32, 64], "num_blocks": [1, 1, 1]}

# name: (arch, (H, W), batch, threads, channels_last, bf16, compile)
VARIANTS = {
    "baseline_5lv_320x256_t2": (SHIPPED, (256, 320), 4, 2, True, False, False),
    "threads1": (SHIPPED, (256, 320), 4, 1, True, False, False),
    "nchw": (SHIPPED, (256, 320), 4, 2, False, False, False),
    "bf16_autocast": (SHIPPED, (256, 320), 4, 2, True, True, False),
    "batch8": (SHIPPED, (256, 320), 8, 2, True, False, False),
    "4_levels": (FOUR, (256, 320), 4, 2, True, False, False),
    "input_scale_0.25_160x128": (SHIPPED, (128, 160), 4, 2, True, False, False),
    "combined_4lv_160x128_t1": (FOUR, (128, 160), 4, 1, True, False, False),
    "combined_batch8": (FOUR, (128, 160), 8, 1, True, False, False),
    "combined_2_threads": (FOUR, (128, 160), 4, 2, True, False, False),
    "crop128_b8_t2_(old_sim_config)": (SHIPPED, (128, 128), 8, 2, True, False, False),
    # the combined shape with larger batches on both threads (fewer, wider oneDNN calls per image)
    "combined_batch8_2_threads": (FOUR, (128, 160), 8, 2, True, False, False),
    "combined_batch16_2_threads": (FOUR, (128, 160), 16, 2, True, False, False),
    # the fine-tune shape of dnanet_sim_v2_fine.pt (input_scale 0.375: 240x192)
    "fine_4lv_240x192_t1": (FOUR, (192, 240), 4, 1, True, False, False),
    "fine_4lv_240x192_t2": (FOUR, (192, 240), 4, 2, True, False, False),
}
QUICK = ["baseline_5lv_320x256_t2", "threads1", "4_levels", "input_scale_0.25_160x128", "combined_4lv_160x128_t1",
         "combined_2_threads"]


class _Runner:
    def __init__(self, arch, hw, batch, threads, channels_last, bf16, compile_):
        import torch

        from levee_inspect.models.dnanet import DNANet
        from levee_inspect.training.losses import deep_supervision_loss

        torch.manual_seed(0)
        self.threads, self.bf16, self.batch = threads, bf16, batch
        fmt = torch.channels_last if channels_last else torch.contiguous_format
        self.model = DNANet(**arch).to(memory_format=fmt)
        self.opt = torch.optim.Adagrad(self.model.parameters(), lr=0.05)
        h, w = hw
        self.x = torch.randn(batch, 1, h, w).contiguous(memory_format=fmt)
        self.y = (torch.rand(batch, 1, h, w) > 0.99).float()
        self.params = sum(p.numel() for p in self.model.parameters())

        def loss_fn(x, y):
            with torch.autocast("cpu", dtype=torch.bfloat16, enabled=bf16):
                outs = self.model(x)
            return deep_supervision_loss(outs, y)

        self.loss_fn = torch.compile(loss_fn) if compile_ else loss_fn
        self.compile_s = None
        if compile_:
            t = time.perf_counter()
            self.step()
            self.compile_s = time.perf_counter() - t

    def step(self) -> float:
        import torch

        torch.set_num_threads(self.threads)
        t = time.perf_counter()
        loss = self.loss_fn(self.x, self.y)
        self.opt.zero_grad(set_to_none=True)
        loss.backward()
        self.opt.step()
        return time.perf_counter() - t


def _sim_frames(root: str, n: int = 8) -> None:
    """A small simulator-layout dataset (640x512 uint16 radiometric TIFF) for the loader timing."""
    import tifffile
    from PIL import Image

    rng = np.random.default_rng(0)
    for d in ("images", "masks", "split"):
        os.makedirs(os.path.join(root, d), exist_ok=True)
    yy, xx = np.mgrid[:512, :640]
    ids = []
    for k in range(n):
        temp = (15 + 3 * np.sin(xx / 90.0) + rng.normal(0, 0.2, (512, 640))).astype(np.float32)
        m = (yy - 200 - 10 * k) ** 2 + (xx - 300) ** 2 < 30**2
        temp[m] -= 2.0
        tifffile.imwrite(os.path.join(root, "images", f"f{k}.tif"), np.round((temp + 273.15) / 0.04).astype(np.uint16))
        Image.fromarray(m.astype(np.uint8) * 255).save(os.path.join(root, "masks", f"f{k}.png"))
        ids.append(f"f{k}")
    with open(os.path.join(root, "split", "train.txt"), "w") as fh:
        fh.write("\n".join(ids) + "\n")


def bench_loader(batches: int = 6, batch: int = 4) -> dict:
    import cv2

    from levee_inspect.training.seg_data import AugmentConfig, Augmenter, BatchLoader, SegDataset, to_uint8

    with tempfile.TemporaryDirectory() as tmp:
        _sim_frames(tmp)
        ds = SegDataset(tmp)
        cfg = AugmentConfig(crop_size=0, scale_min=0.8, scale_max=1.25, contrast_jitter=0.5, base_scale=0.25)
        aug = Augmenter(ds, cfg, cache_dir=os.path.join(tmp, "cache"))
        loader = BatchLoader(aug, batch, seed=0, prefetch=0)
        order = np.arange(len(ds))
        order = np.concatenate([order] * (batches * batch // len(order) + 1))
        loader.make(0, order, 0)  # decode + cache
        for i in range(len(ds)):
            aug.store.get(i)
        t = time.perf_counter()
        for s in range(batches):
            loader.make(0, order, s)
        new_s = (time.perf_counter() - t) / (batches * batch)
        # before: every sample re-enhanced its float frame with np.percentile, then resized
        raws = [ds.load_raw(i)[0] for i in range(len(ds))]
        rng = np.random.default_rng(0)
        t = time.perf_counter()
        for k in range(batches * batch):
            img = to_uint8(raws[k % len(raws)], rng.uniform(0, 3), rng.uniform(97, 100))
            cv2.resize(img, (160, 128), interpolation=cv2.INTER_LINEAR)
        old_s = (time.perf_counter() - t) / (batches * batch)
    return {"loader_images_per_s": 1.0 / new_s, "loader_images_per_s_before": 1.0 / old_s}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--rounds", type=int, default=2)
    ap.add_argument("--steps", type=int, default=2, help="timed steps per variant per round")
    ap.add_argument("--compile", action="store_true", help="also time torch.compile (inductor; minutes to compile)")
    ap.add_argument("--quick", action="store_true", help=f"only {QUICK}")
    ap.add_argument("--only", nargs="*", default=None, help="variant names")
    a = ap.parse_args()
    names = a.only or (QUICK if a.quick else list(VARIANTS))
    variants = {k: VARIANTS[k] for k in names}
    if a.compile:
        variants["compile_combined"] = (FOUR, (128, 160), 4, 1, True, False, True)
    load0 = os.getloadavg()[0]
    runners = {}
    for k, v in variants.items():
        runners[k] = _Runner(*v)
        runners[k].step()  # warm-up: oneDNN primitives, allocator
    times: dict[str, list[float]] = {k: [] for k in runners}
    for _ in range(a.rounds):
        for k, r in runners.items():
            times[k].append(statistics.median(r.step() for _ in range(a.steps)))
    res = {"load_avg_1m_before": load0, "load_avg_1m_after": os.getloadavg()[0], "rounds": a.rounds,
           "steps": a.steps, "variants": {}}
    base_name = next(iter(runners))
    base = None
    for k, r in runners.items():
        med = statistics.median(times[k])
        ips = r.batch / med
        base = ips if base is None else base
        arch, hw, batch, threads, cl, bf16, comp = variants[k]
        res["variants"][k] = {"images_per_s": round(ips, 3), "s_per_step": round(med, 3), "x_baseline": round(ips / base, 2),
                              "levels": len(arch["nb_filter"]), "hw": list(hw), "batch": batch, "threads": threads,
                              "channels_last": cl, "bf16": bf16, "compile": comp, "params": r.params,
                              "compile_s": None if r.compile_s is None else round(r.compile_s, 1)}
        print(f"{k:34s} {ips:7.2f} img/s  {med:7.3f} s/step  x{ips / base:5.2f} vs {base_name}")
    res["loader"] = bench_loader()
    print(f"data loader alone: {res['loader']['loader_images_per_s']:.1f} img/s "
          f"(before: {res['loader']['loader_images_per_s_before']:.1f} img/s)")
    print(json.dumps(res))


if __name__ == "__main__":
    main()
