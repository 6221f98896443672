"""DNA-Net training loop: Soft-IoU over deep supervision, Adagrad, cosine lr, seeded, resumable at any step.

Public API
----------
ModelConfig, TrainingConfig, SegTrainConfig (pydantic, unknown keys are errors)
load_train_config(path | None, overrides: dict | None = None) -> SegTrainConfig   (ConfigError on bad keys)
train(cfg, data_dir, out_dir, split=None, eval_split=None, resume=False, progress=True, eval_data_dir=None,
      test_split=None, stop_after_steps=None, until_epoch=None) -> dict
    eval_split: the VALIDATION split; best.pt is the checkpoint with the best validation IoU (default: the
    layout's val list, e.g. idx_427/val.txt or split/val.txt, when it exists and is disjoint from the
    training split; without one best.pt is the last epoch, chosen on nothing). eval_data_dir: validation
    frames from another dataset (e.g. a simulator dataset of other seeds: whole seeds held out); its val
    list, else its test list. test_split (default: data_dir's test list) is evaluated beside it for the
    learning curve only; nothing is chosen on it.
    Writes OUT/last.pt (resumable: + epoch, step, optimizer, loss sums, wall_s; rewritten at every epoch end
    and every training.checkpoint_minutes inside an epoch), OUT/best.pt (model only), OUT/log.jsonl (one
    JSON per epoch: epoch, step, images, loss, lr, seconds, wall_s, cpu_s, val, test), OUT/config.yaml.
    Returns {"epochs_done", "steps_done", "best": val metrics, "last": val metrics, "test": metrics, "seconds"}.
    stop_after_steps: stop (checkpointed) after this many optimiser steps of this call (tests: an interrupt).
    until_epoch: stop (checkpointed, resumable) at the end of this epoch, e.g. to anneal on a shorter
      cosine afterwards with resume and a smaller epochs (the shipped v2 recipe: Makefile train-dnanet).
evaluate(model, ds, norm, bf16=False, threshold=0.5) -> metrics dict (training.metrics.SegMetrics; the
    dataset's ignore masks are left out)
predict_probs(model, images uint8 list, norm, bf16=False) -> list of (H, W) float32 in [0, 1]
cosine_lr(step, total, lr, min_lr) -> float

Determinism: epoch e shuffles with numpy default_rng([seed, e]); batch s of epoch e is augmented from
default_rng([seed, e, s]) (training.seg_data.BatchLoader); the lr of global step g is the closed-form cosine
min_lr + (lr - min_lr) (1 + cos(pi g / (epochs * steps_per_epoch))) / 2. A run resumed from last.pt at any
step therefore repeats the interrupted one (bit for bit with one thread; tested).
"""

from __future__ import annotations

import json
import math
import time
from pathlib import Path
from typing import Literal

import numpy as np
from pydantic import BaseModel, ConfigDict, Field

from levee_inspect.errors import ConfigError, InputError


class ModelConfig(BaseModel):
    model_config = ConfigDict(extra="forbid")
    nb_filter: list[int] = Field(default_factory=lambda: [16, 32, 64, 128, 256])
    num_blocks: list[int] | Literal["resnet10", "resnet18", "resnet34"] = "resnet18"
    deep_supervision: bool = True
    # > 0: the fine head (models.dnanet): the frames at training.input_scale, the nested U at 1/fine_factor
    # of that, the refined logit at input_scale. 0: DNA-Net as published.
    fine_factor: int = Field(0, ge=0, le=8)
    fine_width: int = Field(8, ge=1)


class TrainingConfig(BaseModel):
    model_config = ConfigDict(extra="forbid")
    epochs: int = Field(1500, ge=1)
    batch_size: int = Field(16, ge=1)
    lr: float = Field(0.05, gt=0)  # DNA-Net repo default; the paper used 0.01
    # adagrad: DNA-Net's own optimiser; adam: Adam (betas 0.9 / 0.999), for the lr sweep (docs/dnanet.md)
    optimizer: Literal["adagrad", "adam"] = "adagrad"
    min_lr: float = Field(1e-5, ge=0)
    weight_decay: float = Field(0.0, ge=0)
    crop_size: int = Field(256, ge=0)  # 0: whole frames at input_scale (a blob seen beside its band)
    scale_min: float = Field(0.5, gt=0)
    scale_max: float = Field(2.0, gt=0)
    hflip: bool = True
    vflip: bool = True
    contrast_jitter: float = Field(0.5, ge=0, le=1)
    seed: int = 0
    threads: int = Field(2, ge=1)
    bf16: bool = False
    eval_every: int = Field(1, ge=1)
    # Frames are resized by input_scale for training and inference (stored in the checkpoint's
    # normalisation; the runner resizes back): large cold regions do not need full resolution.
    input_scale: float = Field(1.0, gt=0, le=1)
    max_minutes: float | None = Field(None, gt=0)  # stop cleanly after this much wall time
    steps_per_epoch: int | None = Field(None, ge=1)  # None: one pass over the training split
    pos_fraction: float = Field(0.0, ge=0, le=1)  # crops placed to hold a target pixel (positive-aware)
    # masks at a reduced scale: null = nearest neighbour; c = area-averaged, target where covered >= c
    # (thin trickles survive input_scale 0.25; seg_data.resize_mask)
    mask_coverage: float | None = Field(None, gt=0, le=1)
    # + object_lambda x (1 - mean soft recall per target object): small and thin objects count as much
    # as large ones (losses.object_recall_loss); 0 = DNA-Net's soft IoU alone
    object_lambda: float = Field(0.0, ge=0)
    checkpoint_minutes: float = Field(5.0, gt=0)  # last.pt inside an epoch at least this often
    channels_last: bool = True
    prefetch: int = Field(2, ge=0)  # batches built ahead by a background thread (0: inline)
    cache_dir: str | None = None  # decoded frames memory-mapped from here (None: in memory)
    # fine-tune: start from this checkpoint's weights (same architecture; a fresh optimiser and lr schedule).
    # A bare file name is looked up in levee_inspect/models/weights/. Ignored on --resume (last.pt has them).
    init_weights: str | None = None
    # init_weights of another DNA-Net (e.g. 4 levels into 5): load every tensor whose name and shape match,
    # leave the rest at their fresh initialisation. With the same nb_filter prefix the nested nodes X^{i,j},
    # i + j < the checkpoint's levels, compute exactly what they computed there; the deeper level, its up
    # path, the fusion block and the heads that moved are new (DNANet's layout in docs/dnanet.md).
    init_partial: bool = False


class SegTrainConfig(BaseModel):
    model_config = ConfigDict(extra="forbid")
    model: ModelConfig = Field(default_factory=ModelConfig)
    training: TrainingConfig = Field(default_factory=TrainingConfig)


def load_train_config(path: str | Path | None, overrides: dict | None = None) -> SegTrainConfig:
    """Read a training config (None: the defaults) and deep-merge `overrides` over it
    (levee_inspect.yamlio: one-line ConfigError naming the file and the key)."""
    from levee_inspect.yamlio import load_model

    return load_model(path, SegTrainConfig, what="training config", overrides=overrides,
                      mapping_hint="keys: model, training")


def arch_of(cfg: SegTrainConfig) -> dict:
    from levee_inspect.models.dnanet import BACKBONES

    nb = cfg.model.num_blocks
    num_blocks = list(BACKBONES[nb]) if isinstance(nb, str) else list(nb)
    # A 4-entry backbone name with fewer levels: use the first levels-1 depths.
    num_blocks = num_blocks[: len(cfg.model.nb_filter) - 1]
    arch = {
        "in_channels": 1,
        "num_classes": 1,
        "nb_filter": list(cfg.model.nb_filter),
        "num_blocks": num_blocks,
        "deep_supervision": cfg.model.deep_supervision,
    }
    if cfg.model.fine_factor:  # absent otherwise: the arch of every checkpoint before the fine head
        arch.update(fine_factor=cfg.model.fine_factor, fine_width=cfg.model.fine_width)
    return arch


def predict_probs(model, images: list[np.ndarray], norm: dict, bf16: bool = False) -> list[np.ndarray]:
    """Fused-head probabilities for (H, W) uint8 images, one at a time (sizes may differ)."""
    from levee_inspect.models.infer import forward_probs

    model.eval()
    return [forward_probs(model, [img], norm, bf16)[0] for img in images]


def evaluate(model, ds, norm: dict, bf16: bool = False, threshold: float = 0.5) -> dict:
    from levee_inspect.training.metrics import SegMetrics

    met = SegMetrics()
    for i in range(len(ds)):
        img, mask = ds.load(i)
        prob = predict_probs(model, [img], norm, bf16)[0]
        met.update(prob > threshold, mask, ds.load_ignore(i, mask.shape))
    return met.result()


def load_matching(model, state_dict: dict) -> tuple[list[str], list[str]]:
    """Copy into `model` every tensor of `state_dict` whose name and shape match one of the model's
    (parameters and buffers); returns (names loaded, names of the model left as initialised)."""
    own = model.state_dict()
    take = {k: v for k, v in state_dict.items() if k in own and tuple(own[k].shape) == tuple(v.shape)}
    model.load_state_dict({**own, **take})
    return sorted(take), sorted(k for k in own if k not in take)


def cosine_lr(step: int, total: int, lr: float, min_lr: float) -> float:
    """lr of global step `step` (0-based) on a cosine from lr to min_lr over `total` steps."""
    frac = min(max(step, 0), total) / max(total, 1)
    return min_lr + (lr - min_lr) * (1 + math.cos(math.pi * frac)) / 2


def _init_path(name: str) -> Path:
    p = Path(name)
    if p.is_file():
        return p
    from levee_inspect.paths import WEIGHTS_DIR

    q = WEIGHTS_DIR / name
    if q.is_file():
        return q
    raise InputError("training.init_weights not found", path=p, hint="give a checkpoint path or a shipped weights file name")


def _sha256(p: Path) -> str:
    import hashlib

    return hashlib.sha256(p.read_bytes()).hexdigest()


def _open_split(root, split, role: str, required: bool):
    from levee_inspect.training.seg_data import SegDataset

    try:
        return SegDataset(root, split, role=role)
    except InputError:
        if required:
            raise
        return None


def train(
    cfg: SegTrainConfig,
    data_dir: str | Path,
    out_dir: str | Path,
    split: str | Path | None = None,
    eval_split: str | Path | None = None,
    resume: bool = False,
    progress: bool = True,
    eval_data_dir: str | Path | None = None,
    test_split: str | Path | None = None,
    stop_after_steps: int | None = None,
    until_epoch: int | None = None,
) -> dict:
    import torch
    import yaml
    from tqdm import tqdm

    from levee_inspect.models.dnanet import NORMALISATION, DNANet, normalise
    from levee_inspect.models.weights_io import load_checkpoint, save_checkpoint
    from levee_inspect.training.losses import deep_supervision_loss, object_weights
    from levee_inspect.training.seg_data import AugmentConfig, Augmenter, BatchLoader, SegDataset

    tc = cfg.training
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    torch.set_num_threads(tc.threads)
    train_ds = SegDataset(data_dir, split, role="train")
    eval_root = eval_data_dir or data_dir
    same_root = Path(eval_root).resolve() == train_ds.root.resolve()
    val_ds = _open_split(eval_root, eval_split, "val", required=eval_split is not None)
    if val_ds is None and not same_root:
        # a separate validation dataset (e.g. other simulator seeds): its test list, all of it held out
        val_ds = _open_split(eval_root, None, "test", required=True)
    if val_ds is not None and same_root and set(val_ds.ids) & set(train_ds.ids):
        if eval_split is not None:
            raise ConfigError(f"train split {train_ds.split_file} and validation split {val_ds.split_file} share ids",
                              hint="checkpoints are chosen on held-out frames: give disjoint splits")
        print(f"note: {val_ds.split_file} overlaps the training split {train_ds.split_file}; no validation split "
              "(best.pt = last epoch). Pass --split with the train-only list to choose on it.")
        val_ds = None
    test_ds = _open_split(data_dir, test_split, "test", required=test_split is not None)
    if test_ds is not None:
        chosen = set(train_ds.ids) | (set(val_ds.ids) if val_ds is not None and same_root else set())
        if set(test_ds.ids) & chosen and test_split is None:
            # the layout's default test list is part of what was trained or chosen on: no test curve
            print(f"note: {test_ds.split_file} overlaps the training or validation split; no test curve "
                  "(evaluate held-out frames with levee-inspect evaluate-seg)")
            test_ds = None
        elif set(test_ds.ids) & chosen:
            raise ConfigError(f"test split {test_ds.split_file} shares ids with the training or validation split",
                              hint="held-out metrics need disjoint splits")
    aug = Augmenter(
        train_ds,
        AugmentConfig(
            crop_size=tc.crop_size, scale_min=tc.scale_min, scale_max=tc.scale_max, hflip=tc.hflip,
            vflip=tc.vflip, contrast_jitter=tc.contrast_jitter, base_scale=tc.input_scale,
            pos_fraction=tc.pos_fraction, mask_coverage=tc.mask_coverage,
        ),
        cache_dir=tc.cache_dir,
    )
    loader = BatchLoader(aug, tc.batch_size, tc.seed, prefetch=tc.prefetch)
    arch = arch_of(cfg)
    torch.manual_seed(tc.seed)
    fmt = torch.channels_last if tc.channels_last else torch.contiguous_format
    model = DNANet(**arch).to(memory_format=fmt)
    if tc.optimizer == "adam":
        opt = torch.optim.Adam(model.parameters(), lr=tc.lr, weight_decay=tc.weight_decay)
    else:
        opt = torch.optim.Adagrad(model.parameters(), lr=tc.lr, weight_decay=tc.weight_decay)
    train_config = {**cfg.model_dump(), "data": str(data_dir), "split": str(train_ds.split_file),
                    "val_split": str(val_ds.split_file) if val_ds else None,
                    "test_split": str(test_ds.split_file) if test_ds else None}
    norm = {**NORMALISATION, "input_scale": tc.input_scale}
    steps = tc.steps_per_epoch or max(len(aug) // tc.batch_size, 1)
    total_steps = tc.epochs * steps
    start_epoch, start_step, best_metrics, best_iou = 0, 0, {}, -1.0
    loss_sum, loss_n, wall_before, cpu_before = 0.0, 0, 0.0, 0.0
    last_path = out / "last.pt"
    if tc.init_weights and not resume:
        init = _init_path(tc.init_weights)
        ck0 = load_checkpoint(init)
        if tc.init_partial:
            loaded, fresh = load_matching(model, ck0["state_dict"])
            if not loaded:
                raise ConfigError("training.init_weights shares no tensor with the model", path=init,
                                  hint="init_partial needs a DNA-Net with the same first widths")
            train_config["init_weights"] = {"path": str(init), "sha256": _sha256(init)[:12], "partial": True,
                                            "loaded_tensors": len(loaded), "fresh_tensors": len(fresh)}
        else:
            if ck0["arch"] != arch:
                raise ConfigError(f"training.init_weights has a different model: checkpoint {ck0['arch']}, config {arch}",
                                  path=init, hint="use the checkpoint's model section, or training.init_partial")
            model.load_state_dict(ck0["state_dict"])
            train_config["init_weights"] = {"path": str(init), "sha256": _sha256(init)[:12]}
    if resume:
        if not last_path.is_file():
            raise InputError("nothing to resume", path=last_path, hint="run without --resume first")
        ck = load_checkpoint(last_path)
        if ck["arch"] != arch:
            raise ConfigError(f"--resume with a different model: checkpoint {ck['arch']}, config {arch}", path=last_path)
        ck_opt = (ck.get("train_config", {}).get("training", {}) or {}).get("optimizer", "adagrad")
        if ck_opt != tc.optimizer:
            raise ConfigError(f"--resume with a different optimizer: checkpoint {ck_opt}, config {tc.optimizer}",
                              path=last_path)
        model.load_state_dict(ck["state_dict"])
        opt.load_state_dict(ck["optimizer"])
        start_epoch, start_step = int(ck["epoch"]), int(ck.get("step", 0))
        loss_sum, loss_n = float(ck.get("loss_sum", 0.0)), int(ck.get("loss_n", 0))
        wall_before = float(ck.get("wall_s", 0.0))
        cpu_before = float(ck.get("cpu_s", 0.0))
        if ck.get("steps_per_epoch", steps) != steps and start_step:
            raise ConfigError("--resume inside an epoch with a different steps_per_epoch", path=last_path)
        best_metrics = ck.get("best_metrics", {}) or {}
        best_iou = float(best_metrics.get("iou", -1.0)) if best_metrics else -1.0
    (out / "config.yaml").write_text(yaml.safe_dump(cfg.model_dump(), sort_keys=False))
    t0, c0 = time.time(), time.process_time()  # wall, and CPU seconds this process got (shared machine)
    last_ckpt_t = t0
    last_metrics: dict = {}
    test_metrics: dict = {}
    done_here = 0

    def ckpt(kind: str, epoch: int, step: int, metrics: dict) -> dict:
        base = {"state_dict": model.state_dict(), "arch": arch, "train_config": train_config,
                "metrics": metrics, "normalisation": dict(norm), "epoch": epoch}
        if kind == "last":
            base.update({"step": step, "steps_per_epoch": steps, "optimizer": opt.state_dict(),
                         "best_metrics": best_metrics, "loss_sum": loss_sum, "loss_n": loss_n,
                         "wall_s": wall_before + time.time() - t0, "cpu_s": cpu_before + time.process_time() - c0})
        return base

    stopped = False
    epoch = start_epoch
    for epoch in range(start_epoch, tc.epochs):
        order = np.random.default_rng([tc.seed, epoch]).permutation(len(aug))
        rng_extra = np.random.default_rng([tc.seed, epoch, 2**31 - 1])  # not a batch stream
        while len(order) < steps * tc.batch_size:
            order = np.concatenate([order, rng_extra.permutation(len(aug))])
        first = start_step if epoch == start_epoch else 0
        if first == 0:
            loss_sum, loss_n = 0.0, 0
        model.train()
        bar = tqdm(total=steps, initial=first, desc=f"epoch {epoch + 1}/{tc.epochs}", disable=not progress, leave=False)
        for s, imgs, masks, valid in loader.batches(epoch, order, first, steps):
            for group in opt.param_groups:
                group["lr"] = cosine_lr(epoch * steps + s, total_steps, tc.lr, tc.min_lr)
            x = normalise(imgs, norm).contiguous(memory_format=fmt)
            y = torch.from_numpy(masks)[:, None].float()
            v = torch.from_numpy(valid)[:, None].float()
            with torch.autocast("cpu", dtype=torch.bfloat16, enabled=tc.bf16):
                outs = model(x)
            ow = torch.from_numpy(object_weights(masks))[:, None] if tc.object_lambda > 0 else None
            loss = deep_supervision_loss(outs, y, valid=v, object_weights=ow, object_lambda=tc.object_lambda)
            opt.zero_grad(set_to_none=True)
            loss.backward()
            opt.step()
            loss_sum += float(loss.detach())
            loss_n += 1
            done_here += 1
            bar.update(1)
            bar.set_postfix(loss=f"{loss_sum / loss_n:.4f}")
            now = time.time()
            over_time = tc.max_minutes is not None and (now - t0) / 60.0 >= tc.max_minutes
            interrupted = stop_after_steps is not None and done_here >= stop_after_steps
            if s + 1 < steps and (interrupted or over_time or now - last_ckpt_t >= 60.0 * tc.checkpoint_minutes):
                save_checkpoint(last_path, ckpt("last", epoch, s + 1, last_metrics))
                last_ckpt_t = now
            if (interrupted or over_time) and s + 1 < steps:
                stopped = True
                break
        bar.close()
        if stopped:
            break
        # epoch end
        gstep = (epoch + 1) * steps
        rec = {"epoch": epoch + 1, "step": gstep, "images": gstep * tc.batch_size,
               "loss": loss_sum / max(loss_n, 1), "lr": cosine_lr(gstep, total_steps, tc.lr, tc.min_lr),
               "seconds": round(time.time() - t0, 1), "wall_s": round(wall_before + time.time() - t0, 1),
               "cpu_s": round(cpu_before + time.process_time() - c0, 1)}
        done = epoch + 1 == tc.epochs
        over_time = tc.max_minutes is not None and (time.time() - t0) / 60.0 >= tc.max_minutes
        interrupted = stop_after_steps is not None and done_here >= stop_after_steps
        interrupted = interrupted or (until_epoch is not None and epoch + 1 >= until_epoch)
        if (epoch + 1) % tc.eval_every == 0 or done or over_time or interrupted:
            if val_ds is not None:
                last_metrics = evaluate(model, val_ds, norm, bf16=tc.bf16)
                rec["val"] = last_metrics
                if last_metrics["iou"] > best_iou:
                    best_iou, best_metrics = last_metrics["iou"], last_metrics
                    save_checkpoint(out / "best.pt", ckpt("best", epoch + 1, 0, best_metrics))
            if test_ds is not None:
                test_metrics = evaluate(model, test_ds, norm, bf16=tc.bf16)
                rec["test"] = test_metrics
            model.train()
        rec["eval_s"] = round(time.time() - t0 - rec["seconds"], 1)
        with open(out / "log.jsonl", "a") as fh:
            fh.write(json.dumps(rec) + "\n")
        if progress:
            tqdm.write(json.dumps(rec))
        loss_sum, loss_n = 0.0, 0
        save_checkpoint(last_path, ckpt("last", epoch + 1, 0, last_metrics))
        last_ckpt_t = time.time()
        if val_ds is None:
            save_checkpoint(out / "best.pt", ckpt("best", epoch + 1, 0, {}))
        if over_time or interrupted:
            stopped = not done
            break
    if stopped:
        last = load_checkpoint(last_path)
        epochs_done, steps_done = int(last["epoch"]), int(last["epoch"]) * steps + int(last.get("step", 0))
    else:
        epochs_done = epoch + 1 if tc.epochs > start_epoch else start_epoch
        steps_done = epochs_done * steps
    return {"epochs_done": epochs_done, "steps_done": steps_done, "best": best_metrics, "last": last_metrics,
            "test": test_metrics, "seconds": round(time.time() - t0, 1)}
