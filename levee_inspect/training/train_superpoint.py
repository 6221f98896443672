"""Training loop of the cross-modal SuperPoint (thermal <-> RGB) on CPU.

Public API
----------
TrainConfig (pydantic; unknown keys are errors) - see configs/train/superpoint_xmodal.yaml
detector_loss(semi, label, valid) -> scalar: cross-entropy over the 65 cell classes on valid cells
descriptor_loss(desc_a, desc_b, pts_a, pts_b, pts_valid, temperature, neg_radius_px)
    -> (scalar loss, top-1 accuracy): symmetric InfoNCE over sampled correspondences; negatives closer
    than neg_radius_px to the positive are masked out (they are the same place at 1/8 resolution)
train(cfg, out_dir, log=print) -> dict of final metrics; writes out_dir/superpoint_xmodal.pt
    ({"state_dict", "config", "meta"}), out_dir/train_log.jsonl and out_dir/recipe.json.

Method: each sample is a thermal view and an RGB view of the same ground, each warped by its own random
homography and photometric change (levee_inspect.training.pairs_data.PairSampler). Detector targets are
pseudo labels: points that are corners in BOTH modalities (geometric mean of the two Shi-Tomasi responses),
so the detector learns to fire where the other modality will fire too. Descriptors are pulled together at
homography-corresponding points and pushed apart from the other sampled points (InfoNCE).
"""

from __future__ import annotations

import json
import math
import time
from pathlib import Path

from pydantic import BaseModel, ConfigDict


class TrainConfig(BaseModel):
    model_config = ConfigDict(extra="forbid")

    widths: tuple[int, int, int, int, int] = (16, 32, 64, 64, 128)
    desc_dim: int = 128
    crop_px: int = 160
    batch_size: int = 8
    minutes: float = 30.0
    max_steps: int = 100000
    lr: float = 1e-3
    weight_decay: float = 1e-4
    warmup_steps: int = 100
    temperature: float = 0.07
    neg_radius_px: float = 8.0
    det_weight: float = 1.0
    desc_weight: float = 1.0
    mono_prob: float = 0.25
    synth_dir: str | None = None
    synth_dirs: list[str] = []
    init_weights: str | None = None
    synth_max_pairs: int = 400
    synth_prob: float = 0.3
    datasets_root: str | None = None
    seed: int = 0
    threads: int = 2
    bf16: bool = True
    save_every_steps: int = 100
    log_every_steps: int = 20
    dense_desc: bool = True
    zoom_range: tuple[float, float] = (0.75, 1.3)
    # per-view random shift, fraction of half the crop: views must not share their crop position, or the
    # network learns absolute position (from the padding) instead of appearance
    max_shift_frac: float = 0.5


def detector_loss(semi, label, valid):
    """semi (B, 65, Hc, Wc) logits; label (B, Hc, Wc) int64 in [0, 64]; valid (B, Hc, Wc) bool."""
    import torch.nn.functional as F

    ce = F.cross_entropy(semi.float(), label, reduction="none")
    v = valid.float()
    return (ce * v).sum() / v.sum().clamp(min=1.0)


def _sample_dense(desc, pts, cell: int = 8):
    """desc (B, D, Hc, Wc), pts (B, N, 2) px -> (B, N, D) L2-normalised (differentiable)."""
    import torch
    import torch.nn.functional as F

    hc, wc = desc.shape[2], desc.shape[3]
    gx = (pts[..., 0] - (cell / 2 - 0.5)) / cell
    gy = (pts[..., 1] - (cell / 2 - 0.5)) / cell
    grid = torch.stack([2 * gx / (wc - 1) - 1, 2 * gy / (hc - 1) - 1], dim=-1)[:, None]
    s = F.grid_sample(desc.float(), grid.float(), mode="bilinear", padding_mode="border", align_corners=True)
    return F.normalize(s[:, :, 0].transpose(1, 2), p=2, dim=-1)


def descriptor_loss(desc_a, desc_b, pts_a, pts_b, pts_valid, temperature: float = 0.07, neg_radius_px: float = 8.0):
    import torch
    import torch.nn.functional as F

    da = _sample_dense(desc_a, pts_a)
    db = _sample_dense(desc_b, pts_b)
    logits = torch.einsum("bnd,bmd->bnm", da, db) / temperature
    n = logits.shape[1]
    eye = torch.eye(n, dtype=torch.bool)[None]
    dist_b = torch.cdist(pts_b, pts_b)
    dist_a = torch.cdist(pts_a, pts_a)
    near = ((dist_b < neg_radius_px) | (dist_a < neg_radius_px)) & ~eye
    pv = pts_valid
    col_bad = ~pv[:, None, :] | near
    masked = logits.masked_fill(col_bad, -1e4)
    masked_t = logits.transpose(1, 2).masked_fill(col_bad, -1e4)
    tgt = torch.arange(n)[None].expand(logits.shape[0], n)
    l_ab = F.cross_entropy(masked.reshape(-1, n), tgt.reshape(-1), reduction="none").view(-1, n)
    l_ba = F.cross_entropy(masked_t.reshape(-1, n), tgt.reshape(-1), reduction="none").view(-1, n)
    v = pv.float()
    loss = ((l_ab + l_ba) * 0.5 * v).sum() / v.sum().clamp(min=1.0)
    acc = ((masked.argmax(-1) == tgt).float() * v).sum() / v.sum().clamp(min=1.0)
    return loss, acc


def _dense_correspondences(H_ab, crop_px: int, cell: int = 8, margin: float = 6.0):
    """Every cell centre of view a and its homography image in view b: (B, N, 2), (B, N, 2), (B, N) valid.
    Using all cells gives ~400 positives per crop instead of ~100 sampled ones at no extra network cost."""
    import torch

    c = torch.arange(crop_px // cell, dtype=torch.float64) * cell + (cell / 2 - 0.5)
    ys, xs = torch.meshgrid(c, c, indexing="ij")
    pa = torch.stack([xs.flatten(), ys.flatten(), torch.ones(xs.numel(), dtype=torch.float64)], 1)
    q = torch.einsum("bij,nj->bni", H_ab.double(), pa)
    pb = q[..., :2] / q[..., 2:3]
    inside = ((pb >= margin) & (pb < crop_px - margin)).all(-1)
    pa2 = pa[None, :, :2].expand(H_ab.shape[0], -1, -1)
    return pa2.float(), pb.float(), inside


def _batch_to_torch(b: dict) -> dict:
    import torch

    return {k: torch.from_numpy(v) for k, v in b.items()}


def train(cfg: TrainConfig, out_dir: Path, log=print) -> dict:
    import torch

    from levee_inspect.models.superpoint import SuperPoint, SuperPointConfig
    from levee_inspect.training.pairs_data import (
        PairSampler,
        default_datasets_root,
        mono_thermal_images,
        read_split,
        synth_pairs,
    )

    torch.set_num_threads(max(1, int(cfg.threads)))
    torch.manual_seed(cfg.seed)
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    root = Path(cfg.datasets_root) if cfg.datasets_root else default_datasets_root()
    real = read_split(root, "train")
    synth = []
    for d in ([cfg.synth_dir] if cfg.synth_dir else []) + list(cfg.synth_dirs):
        if not (Path(d) / "pairs").is_dir():
            log(f"warning: no simulated pairs in {d} (run levee-inspect synth-dataset first); skipping it")
            continue
        synth += synth_pairs(Path(d))
    synth = synth[: cfg.synth_max_pairs]
    mono = mono_thermal_images(root) if cfg.mono_prob > 0 else []
    sampler = PairSampler(
        real, mono, crop_px=cfg.crop_px, seed=cfg.seed, mono_prob=cfg.mono_prob, datasets_root=root,
        synth=synth, synth_prob=cfg.synth_prob, zoom_range=tuple(cfg.zoom_range),
        max_shift_frac=cfg.max_shift_frac,
    )
    log(f"data: {len(real)} real train pairs, {len(synth)} simulated pairs, {len(mono)} mono thermal frames")

    net_cfg = SuperPointConfig(widths=tuple(cfg.widths), desc_dim=cfg.desc_dim)
    net = SuperPoint(net_cfg)
    if cfg.init_weights:
        # continue from an earlier run (same architecture), e.g. to add simulated pairs
        obj = torch.load(Path(cfg.init_weights), map_location="cpu", weights_only=True)
        net.load_state_dict(obj["state_dict"] if "state_dict" in obj else obj, strict=True)
        log(f"initialised from {cfg.init_weights}")
    net.train()
    opt = torch.optim.AdamW(net.parameters(), lr=cfg.lr, weight_decay=cfg.weight_decay)
    budget_s = cfg.minutes * 60.0
    t0 = time.time()
    step = 0
    ema: dict[str, float] = {}
    logf = open(out_dir / "train_log.jsonl", "w")

    def save(final: bool) -> None:
        meta = {
            "steps": step,
            "minutes": (time.time() - t0) / 60.0,
            "n_real_pairs": len(real),
            "n_synth_pairs": len(synth),
            "n_mono": len(mono),
            "train_config": cfg.model_dump(),
            "final": final,
            **{f"ema_{k}": v for k, v in ema.items()},
        }
        state = {k: v.detach().clone().float() for k, v in net.state_dict().items()}
        tmp = out_dir / "superpoint_xmodal.pt.tmp"
        torch.save({"state_dict": state, "config": net_cfg.to_dict(), "meta": meta}, tmp)
        tmp.replace(out_dir / "superpoint_xmodal.pt")

    while step < cfg.max_steps:
        frac = (time.time() - t0) / budget_s
        if frac >= 1.0:
            break
        # warmup then cosine over the wall-clock budget (steps per second is unknown in advance)
        lr = cfg.lr * min(1.0, (step + 1) / cfg.warmup_steps) * 0.5 * (1 + math.cos(math.pi * min(frac, 1.0)))
        for g in opt.param_groups:
            g["lr"] = lr
        b = _batch_to_torch(sampler.batch(cfg.batch_size))
        imgs = torch.cat([b["img_a"], b["img_b"]], dim=0)
        with torch.autocast("cpu", dtype=torch.bfloat16, enabled=cfg.bf16):
            semi, desc = net(imgs)
        n = cfg.batch_size
        l_det = detector_loss(semi[:n], b["label_a"], b["valid_a"]) + detector_loss(semi[n:], b["label_b"], b["valid_b"])
        pa, pb, pv = b["pts_a"], b["pts_b"], b["pts_valid"]
        if cfg.dense_desc:
            ga, gb, gv = _dense_correspondences(b["H_ab"], cfg.crop_px)
            # only cells whose content is real source pixels (not the reflected border) in both views
            hc = cfg.crop_px // 8
            cb = (gb // 8).long().clamp(0, hc - 1)
            in_b = b["valid_b"].view(n, -1).gather(1, cb[..., 1] * hc + cb[..., 0])
            gv = gv & b["valid_a"].view(n, -1) & in_b
            pa, pb, pv = torch.cat([pa, ga], 1), torch.cat([pb, gb], 1), torch.cat([pv, gv], 1)
        l_desc, acc = descriptor_loss(desc[:n], desc[n:], pa, pb, pv, cfg.temperature, cfg.neg_radius_px)
        loss = cfg.det_weight * 0.5 * l_det + cfg.desc_weight * l_desc
        opt.zero_grad(set_to_none=True)
        loss.backward()
        torch.nn.utils.clip_grad_norm_(net.parameters(), 5.0)
        opt.step()
        step += 1
        for k, v in (("loss", loss.item()), ("det", l_det.item() * 0.5), ("desc", l_desc.item()), ("acc", acc.item())):
            ema[k] = v if k not in ema else 0.9 * ema[k] + 0.1 * v
        if step % cfg.log_every_steps == 0:
            rec = {"step": step, "s": round(time.time() - t0, 1), "lr": lr, **{k: round(v, 4) for k, v in ema.items()}}
            logf.write(json.dumps(rec) + "\n")
            logf.flush()
            log(json.dumps(rec))
        if step % cfg.save_every_steps == 0:
            save(final=False)
    save(final=True)
    logf.close()
    result = {"steps": step, "minutes": (time.time() - t0) / 60.0, **ema}
    (out_dir / "recipe.json").write_text(json.dumps({"train_config": cfg.model_dump(), "result": result}, indent=2))
    return result
