import json
from pathlib import Path

import numpy as np
import pytest
import tifffile
from PIL import Image

from levee_inspect.errors import ConfigError, FrameSkip, InputError
from levee_inspect.training.seg_data import AugmentConfig, Augmenter, SegDataset, read_radiometric_tiff
from levee_inspect.training.train_seg import load_train_config, train

SIRST = Path(__file__).resolve().parents[3] / ".." / "shared" / "datasets" / "nuaa_sirst_v1"


def _sim_dataset(root: Path, n=6, h=40, w=48, seed=0, scale=0.04, offset_c=-273.15):
    """Simulator layout: uint16 radiometric TIFF, 0/255 mask PNG, split/train.txt, split/test.txt."""
    rng = np.random.default_rng(seed)
    for d in ("images", "masks", "split"):
        (root / d).mkdir(parents=True, exist_ok=True)
    ids = []
    yy, xx = np.mgrid[:h, :w]
    for k in range(n):
        temp_c = (22.0 + rng.normal(0, 0.3, (h, w))).astype(np.float32)
        cy, cx = rng.integers(8, h - 8), rng.integers(8, w - 8)
        mask = (yy - cy) ** 2 + (xx - cx) ** 2 <= 16
        temp_c[mask] -= 4.0  # a cold puddle
        counts = np.round((temp_c - offset_c) / scale).astype(np.uint16)
        desc = json.dumps({"radiometric": {"scale": scale, "offset_c": offset_c}})
        tifffile.imwrite(root / "images" / f"s{k:03d}.tif", counts, description=desc)
        Image.fromarray(mask.astype(np.uint8) * 255).save(root / "masks" / f"s{k:03d}.png")
        ids.append(f"s{k:03d}")
    (root / "split" / "train.txt").write_text("\n".join(ids[: n - 2]) + "\n")
    (root / "split" / "test.txt").write_text("\n".join(ids[n - 2 :]) + "\n")
    return ids


def test_sim_layout_reads_radiometry_and_enhances_cold_bright(tmp_path):
    _sim_dataset(tmp_path, scale=0.01, offset_c=-100.0)
    ds = SegDataset(tmp_path, role="train")
    assert ds.layout == "sim" and len(ds) == 4
    raw, mask = ds.load_raw(0)
    assert raw.dtype == np.float32 and abs(float(np.median(raw)) - 22.0) < 0.2
    img, mask = ds.load(0)
    assert img.dtype == np.uint8 and img[mask].mean() > img[~mask].mean() + 100  # cold is bright
    assert SegDataset(tmp_path, role="test").ids == ["s004", "s005"]


def test_bad_inputs(tmp_path):
    with pytest.raises(InputError):
        SegDataset(tmp_path)
    _sim_dataset(tmp_path)
    (tmp_path / "split" / "bad.txt").write_text("s000\nmissing_id\n")
    with pytest.raises(InputError, match="missing_id"):
        SegDataset(tmp_path, split="split/bad.txt")
    tifffile.imwrite(tmp_path / "f.tif", np.zeros((4, 4), np.float32))
    with pytest.raises(FrameSkip):
        read_radiometric_tiff(tmp_path / "f.tif")


def test_augmenter_crops_flips_and_keeps_mask_aligned(tmp_path):
    _sim_dataset(tmp_path)
    aug = Augmenter(SegDataset(tmp_path), AugmentConfig(crop_size=64, scale_min=0.9, scale_max=1.6))
    rng = np.random.default_rng(0)
    for _ in range(6):
        img, m, valid = aug.sample(0, rng)
        assert img.shape == (64, 64) and m.shape == (64, 64) and img.dtype == np.uint8
        # the 40x48 frame scaled by <= 1.6 is padded to 64: the padding is not valid
        assert not valid.all() and valid.any()
        if m.any():
            assert img[m].mean() > img[~m].mean() + 50


def test_config_unknown_keys_are_errors(tmp_path):
    p = tmp_path / "c.yaml"
    p.write_text("model: {nb_filter: [4, 8]}\ntraining: {epochs: 2, lr_typo: 0.1}\n")
    with pytest.raises(ConfigError, match="lr_typo"):
        load_train_config(p)
    p.write_text("optimiser: sgd\n")
    with pytest.raises(ConfigError):
        load_train_config(p)
    cfg = load_train_config(None)
    assert cfg.training.epochs == 1500 and cfg.model.nb_filter == [16, 32, 64, 128, 256]


def test_two_step_training_reduces_loss_and_resumes(tmp_path):
    import torch

    from levee_inspect.models.weights_io import load_checkpoint

    data = tmp_path / "data"
    _sim_dataset(data, n=6)
    cfg = load_train_config(None, {
        "model": {"nb_filter": [4, 8, 8], "num_blocks": [1, 1]},
        "training": {"epochs": 2, "batch_size": 4, "crop_size": 32, "threads": 1, "lr": 0.05,
                     "steps_per_epoch": 1, "scale_min": 1.0, "scale_max": 1.0, "contrast_jitter": 0.0},
    })
    out = tmp_path / "run"
    res = train(cfg, data, out, progress=False)
    assert res["epochs_done"] == 2
    log = [json.loads(line) for line in (out / "log.jsonl").read_text().splitlines()]
    assert len(log) == 2 and log[1]["loss"] < log[0]["loss"]
    # no validation split in this layout: the test split is reported, best.pt is the last epoch
    assert 0.0 <= log[1]["test"]["iou"] <= 1.0 and log[1]["test"]["n_images"] == 2 and "val" not in log[1]
    assert log[1]["step"] == 2 and log[1]["images"] == 8
    last = load_checkpoint(out / "last.pt")
    assert last["epoch"] == 2 and last["arch"]["nb_filter"] == [4, 8, 8]
    assert set(load_checkpoint(out / "best.pt")) >= {"state_dict", "arch", "train_config", "metrics", "normalisation"}
    # resume with a longer schedule: continues at epoch 3 from the saved weights, lr back on the
    # cosine curve of the new length (not stuck at the old schedule's minimum)
    cfg4 = cfg.model_copy(update={"training": cfg.training.model_copy(update={"epochs": 4})})
    res4 = train(cfg4, data, out, resume=True, progress=False)
    assert res4["epochs_done"] == 4
    log = [json.loads(line) for line in (out / "log.jsonl").read_text().splitlines()]
    assert [r["epoch"] for r in log] == [1, 2, 3, 4]
    assert log[2]["loss"] < log[0]["loss"]
    min_lr = cfg.training.min_lr
    assert log[2]["lr"] == pytest.approx(min_lr + (0.05 - min_lr) * (1 + np.cos(np.pi * 3 / 4)) / 2, rel=1e-6)
    resumed = load_checkpoint(out / "last.pt")
    assert resumed["epoch"] == 4
    assert any(not torch.equal(resumed["state_dict"][k], last["state_dict"][k]) for k in last["state_dict"])
    bad = cfg.model_copy(update={"model": cfg.model.model_copy(update={"nb_filter": [2, 4, 4]})})
    with pytest.raises(ConfigError):
        train(bad, data, out, resume=True, progress=False)


@pytest.mark.shared
def test_nuaa_sirst_layout_and_misc111_correction():
    if not SIRST.is_dir():
        pytest.skip("shared datasets not present")
    ds = SegDataset(SIRST, role="test")  # idx_427/test.txt
    assert len(ds) == 86 and ds.layout == "sirst"
    i = ds.ids.index("Misc_111")
    img, mask = ds.load(i)
    assert img.shape == mask.shape == (220, 325)  # the v2 corrected mask, not the 592x400 v1 one
    assert mask.any() and img.dtype == np.uint8
    assert len(SegDataset(SIRST, role="train")) == 341


def test_winter_samples_use_warm_polarity(tmp_path):
    ids = _sim_dataset(tmp_path, n=4)
    # make s001 a winter sample whose hazard is WARM, as the simulator renders groundwater under frost
    import cv2

    m = cv2.imread(str(tmp_path / "masks" / "s001.png"), 0) > 0
    temp_c = np.full(m.shape, -5.0, np.float32)
    temp_c[m] = 4.5
    tifffile.imwrite(tmp_path / "images" / "s001.tif", np.round((temp_c + 273.15) / 0.04).astype(np.uint16))
    (tmp_path / "samples.csv").write_text("id,season\n" + "".join(f"{i},{'winter' if i == 's001' else 'summer'}\n" for i in ids))
    ds = SegDataset(tmp_path, role="train")
    assert ds.polarity_of(1) == "warm" and ds.polarity_of(0) == "cold"
    for k in (0, 1):
        img, mask = ds.load(k)
        assert img[mask].mean() > img[~mask].mean() + 100  # the target is bright either way


def test_train_then_evaluate_seg_cli_json_last_line(tmp_path):
    from click.testing import CliRunner

    from levee_inspect.cli import cli

    data = tmp_path / "data"
    _sim_dataset(data, n=5)
    cfg = tmp_path / "c.yaml"
    cfg.write_text("model: {nb_filter: [2, 4, 4], num_blocks: [1, 1]}\n"
                   "training: {epochs: 1, batch_size: 2, crop_size: 32, threads: 1, steps_per_epoch: 1}\n")
    r = CliRunner().invoke(cli, ["train", "--data", str(data), "-c", str(cfg), "--out", str(tmp_path / "run"), "--no-progress"])
    assert r.exit_code == 0, r.output
    assert json.loads(r.output.strip().splitlines()[-1])["epochs_done"] == 1
    r = CliRunner().invoke(cli, ["evaluate-seg", "--weights", str(tmp_path / "run" / "best.pt"), "--data", str(data), "--fp32"])
    assert r.exit_code == 0, r.output
    res = json.loads(r.output.strip().splitlines()[-1])
    assert {"iou", "niou", "pd", "fa_e6", "pf", "n_images"} <= set(res) and res["n_images"] == 2


def test_evaluate_seg_zero_model_predicts_nothing(tmp_path):
    import torch
    from click.testing import CliRunner

    from levee_inspect.cli import cli
    from levee_inspect.models.dnanet import NORMALISATION, DNANet
    from levee_inspect.models.weights_io import save_checkpoint

    data = tmp_path / "data"
    _sim_dataset(data, n=4)
    arch = {"in_channels": 1, "num_classes": 1, "nb_filter": [1, 1], "num_blocks": [1], "deep_supervision": False}
    sd = {k: torch.zeros_like(v) if v.dtype.is_floating_point else v for k, v in DNANet(**arch).state_dict().items()}
    ck = {"state_dict": sd, "arch": arch, "train_config": {}, "metrics": {}, "normalisation": dict(NORMALISATION)}
    w = save_checkpoint(tmp_path / "zero.pt", ck)
    r = CliRunner().invoke(cli, ["evaluate-seg", "--weights", str(w), "--data", str(data), "--json", "--fp32"])
    assert r.exit_code == 0, r.output
    res = json.loads(r.output.strip().splitlines()[-1])
    # zero weights: logit 0, p = 0.5, not above the 0.5 threshold -> nothing predicted
    assert res["pd"] == 0.0 and res["iou"] == 0.0 and res["fa_e6"] == 0.0 and res["pf"] == 0.0
    assert res["n_images"] == 2 and res["niou"] == 0.0


def _tiny_cfg(**training):
    base = {"epochs": 3, "batch_size": 2, "crop_size": 32, "threads": 1, "lr": 0.05, "steps_per_epoch": 3,
            "scale_min": 0.8, "scale_max": 1.2, "contrast_jitter": 0.5, "prefetch": 2}
    return load_train_config(None, {"model": {"nb_filter": [4, 8, 8], "num_blocks": [1, 1]},
                                    "training": {**base, **training}})


def test_resume_inside_an_epoch_repeats_the_run_exactly(tmp_path):
    import torch

    from levee_inspect.models.weights_io import load_checkpoint

    data = tmp_path / "data"
    _sim_dataset(data, n=7)
    cfg = _tiny_cfg()
    train(cfg, data, tmp_path / "full", progress=False)
    # the same run interrupted after 4 of its 9 steps (mid epoch 2) and resumed
    r = train(cfg, data, tmp_path / "cut", progress=False, stop_after_steps=4)
    assert r["steps_done"] == 4 and r["epochs_done"] == 1
    mid = load_checkpoint(tmp_path / "cut" / "last.pt")
    assert mid["epoch"] == 1 and mid["step"] == 1
    r = train(cfg, data, tmp_path / "cut", resume=True, progress=False)
    assert r["epochs_done"] == 3 and r["steps_done"] == 9
    a = load_checkpoint(tmp_path / "full" / "last.pt")
    b = load_checkpoint(tmp_path / "cut" / "last.pt")
    for k in a["state_dict"]:
        assert torch.equal(a["state_dict"][k], b["state_dict"][k]), k
    la = [json.loads(x) for x in (tmp_path / "full" / "log.jsonl").read_text().splitlines()]
    lb = [json.loads(x) for x in (tmp_path / "cut" / "log.jsonl").read_text().splitlines()]
    assert [x["loss"] for x in la] == [x["loss"] for x in lb]  # epoch 2's loss mean spans the interrupt


def test_best_is_chosen_on_validation_and_test_is_only_reported(tmp_path):
    from levee_inspect.models.weights_io import load_checkpoint

    data = tmp_path / "data"
    ids = _sim_dataset(data, n=8)
    (data / "split" / "train.txt").write_text("\n".join(ids[:4]) + "\n")
    (data / "split" / "val.txt").write_text("\n".join(ids[4:6]) + "\n")
    (data / "split" / "test.txt").write_text("\n".join(ids[6:]) + "\n")
    res = train(_tiny_cfg(epochs=2, steps_per_epoch=1), data, tmp_path / "run", progress=False)
    log = [json.loads(x) for x in (tmp_path / "run" / "log.jsonl").read_text().splitlines()]
    assert all(r["val"]["n_images"] == 2 and r["test"]["n_images"] == 2 for r in log)
    best = load_checkpoint(tmp_path / "run" / "best.pt")
    assert best["metrics"]["iou"] == max(r["val"]["iou"] for r in log) == res["best"]["iou"]
    assert best["train_config"]["val_split"].endswith("val.txt")
    # an explicit validation split that overlaps the training split is refused
    (data / "split" / "bad_val.txt").write_text(ids[0] + "\n")
    with pytest.raises(ConfigError, match="share ids"):
        train(_tiny_cfg(epochs=1, steps_per_epoch=1), data, tmp_path / "run2", eval_split="split/bad_val.txt", progress=False)
    # training on every frame (the layout's test list included): the default test list is dropped, an
    # explicit one that overlaps is refused
    (data / "split" / "all.txt").write_text("\n".join(ids[:4] + ids[6:]) + "\n")
    train(_tiny_cfg(epochs=1, steps_per_epoch=1), data, tmp_path / "run3", split="split/all.txt", progress=False)
    log3 = [json.loads(x) for x in (tmp_path / "run3" / "log.jsonl").read_text().splitlines()]
    assert "test" not in log3[-1] and log3[-1]["val"]["n_images"] == 2
    with pytest.raises(ConfigError, match="shares ids"):
        train(_tiny_cfg(epochs=1, steps_per_epoch=1), data, tmp_path / "run4", split="split/all.txt",
              test_split="split/test.txt", progress=False)


def test_ignore_masks_leave_pixels_out_of_loss_and_metrics(tmp_path):
    import torch

    from levee_inspect.training.losses import soft_iou_loss
    from levee_inspect.training.metrics import SegMetrics

    data = tmp_path / "data"
    ids = _sim_dataset(data, n=4)
    (data / "ignore").mkdir()
    img0, mask0 = SegDataset(data).load(0)
    ign = np.zeros(mask0.shape, np.uint8)
    ign[:, :10] = 255
    Image.fromarray(ign).save(data / "ignore" / f"{ids[0]}.png")
    ds = SegDataset(data)
    assert ds.load_ignore(0).sum() == ign.astype(bool).sum() and ds.load_ignore(1) is None
    aug = Augmenter(ds, AugmentConfig(crop_size=0, scale_min=1.0, scale_max=1.0, hflip=False, vflip=False,
                                      contrast_jitter=0.0))
    img, m, valid = aug.sample(0, np.random.default_rng(0))
    assert img.shape == mask0.shape and (img == img0).all()  # whole frame, the pipeline's enhancement
    assert not valid[:, :10].any() and valid[:, 10:].all()
    # loss: a wrong prediction inside the ignored band changes nothing
    t = torch.zeros(1, 1, 8, 8)
    t[..., 4:, 4:] = 1
    v = torch.ones(1, 1, 8, 8)
    v[..., :, :2] = 0
    good = torch.where(t > 0, 10.0, -10.0)
    bad = good.clone()
    bad[..., :, :2] = 10.0
    assert soft_iou_loss(bad, t, valid=v).item() == pytest.approx(soft_iou_loss(good, t, valid=v).item(), abs=1e-6)
    assert soft_iou_loss(bad, t).item() > soft_iou_loss(good, t).item() + 0.1
    # metrics: a false alarm inside the ignore mask is not counted
    gt = np.zeros((20, 20), bool)
    gt[10:14, 10:14] = True
    pred = gt.copy()
    pred[2:5, 2:5] = True
    ignore = np.zeros_like(gt)
    ignore[:8, :8] = True
    a, b = SegMetrics(), SegMetrics()
    a.update(pred, gt)
    b.update(pred, gt, ignore)
    assert a.result()["fa_e6"] > 0 and b.result()["fa_e6"] == 0 and b.result()["iou"] == 1.0


def test_positive_aware_crops_hold_targets(tmp_path):
    _sim_dataset(tmp_path, n=4, h=120, w=160)
    ds = SegDataset(tmp_path)
    rng = np.random.default_rng(1)
    on = Augmenter(ds, AugmentConfig(crop_size=16, scale_min=1.0, scale_max=1.0, pos_fraction=1.0))
    off = Augmenter(ds, AugmentConfig(crop_size=16, scale_min=1.0, scale_max=1.0, pos_fraction=0.0))
    hits_on = sum(on.sample(k % 2, rng)[1].any() for k in range(40))
    hits_off = sum(off.sample(k % 2, rng)[1].any() for k in range(40))
    assert hits_on == 40 and hits_off < 20


def test_frame_store_memory_maps_and_matches(tmp_path):
    _sim_dataset(tmp_path / "d", n=4)
    ds = SegDataset(tmp_path / "d")
    cfg = AugmentConfig(crop_size=32, contrast_jitter=1.0)
    a = Augmenter(ds, cfg, cache_dir=tmp_path / "cache")
    b = Augmenter(ds, cfg)
    x1 = a.sample(1, np.random.default_rng(5))
    x2 = b.sample(1, np.random.default_rng(5))
    assert all((p == q).all() for p, q in zip(x1, x2, strict=True))
    assert isinstance(a.store.get(1)["raw"], np.memmap)
    # decoded lazily: frame 1 only (u8, mask, raw, pct; no ignore mask in this dataset)
    assert sorted(p.name.split(".", 1)[1] for p in (tmp_path / "cache").rglob("*.npy")) == ["mask.npy", "pct.npy", "raw.npy", "u8.npy"]


def test_validation_from_another_dataset_via_cli(tmp_path):
    from click.testing import CliRunner

    from levee_inspect.cli import cli
    from levee_inspect.models.weights_io import load_checkpoint

    _sim_dataset(tmp_path / "seed0", n=5, seed=0)
    _sim_dataset(tmp_path / "seed1", n=5, seed=1)  # other seeds: its test list validates
    cfg = tmp_path / "c.yaml"
    cfg.write_text("model: {nb_filter: [2, 4, 4], num_blocks: [1, 1]}\n"
                   "training: {epochs: 1, batch_size: 2, crop_size: 32, threads: 1, steps_per_epoch: 1}\n")
    r = CliRunner().invoke(cli, ["train", "--data", str(tmp_path / "seed0"), "--val-data", str(tmp_path / "seed1"),
                                 "-c", str(cfg), "--out", str(tmp_path / "run"), "--no-progress"])
    assert r.exit_code == 0, r.output
    best = load_checkpoint(tmp_path / "run" / "best.pt")
    assert "seed1" in best["train_config"]["val_split"] and best["metrics"]["n_images"] == 2
    log = json.loads((tmp_path / "run" / "log.jsonl").read_text().splitlines()[0])
    assert log["val"]["n_images"] == 2 and log["test"]["n_images"] == 2


def test_adam_option_trains_and_resume_refuses_another_optimizer(tmp_path):
    from levee_inspect.models.weights_io import load_checkpoint

    data = tmp_path / "data"
    _sim_dataset(data, n=6)
    cfg = _tiny_cfg(epochs=2, steps_per_epoch=2, optimizer="adam", lr=1e-3)
    train(cfg, data, tmp_path / "run", progress=False, stop_after_steps=2)
    last = load_checkpoint(tmp_path / "run" / "last.pt")
    assert "exp_avg" in next(iter(last["optimizer"]["state"].values()))  # Adam's moments, not Adagrad's sum
    with pytest.raises(ConfigError, match="different optimizer"):
        train(_tiny_cfg(epochs=2, steps_per_epoch=2), data, tmp_path / "run", resume=True, progress=False)
    res = train(cfg, data, tmp_path / "run", resume=True, progress=False)
    assert res["epochs_done"] == 2


def test_until_epoch_stops_cleanly_and_resume_anneals_on_a_shorter_cosine(tmp_path):
    from levee_inspect.models.weights_io import load_checkpoint

    data = tmp_path / "data"
    _sim_dataset(data, n=6)
    res = train(_tiny_cfg(epochs=6, steps_per_epoch=1), data, tmp_path / "run", progress=False, until_epoch=2)
    assert res["epochs_done"] == 2 and load_checkpoint(tmp_path / "run" / "last.pt")["epoch"] == 2
    res = train(_tiny_cfg(epochs=3, steps_per_epoch=1), data, tmp_path / "run", resume=True, progress=False)
    log = [json.loads(x) for x in (tmp_path / "run" / "log.jsonl").read_text().splitlines()]
    assert res["epochs_done"] == 3 and [r["epoch"] for r in log] == [1, 2, 3]
    assert log[-1]["lr"] == pytest.approx(_tiny_cfg().training.min_lr)  # annealed to the end of the 3-epoch cosine


def test_init_weights_starts_from_a_checkpoint_and_refuses_another_model(tmp_path):
    import torch

    from levee_inspect.models.weights_io import load_checkpoint

    data = tmp_path / "data"
    _sim_dataset(data, n=6)
    train(_tiny_cfg(epochs=1, steps_per_epoch=2), data, tmp_path / "a", progress=False)
    a = load_checkpoint(tmp_path / "a" / "last.pt")
    cfg = _tiny_cfg(epochs=1, steps_per_epoch=1, init_weights=str(tmp_path / "a" / "last.pt"), lr=1e-9, min_lr=0.0)
    train(cfg, data, tmp_path / "b", progress=False)
    b = load_checkpoint(tmp_path / "b" / "last.pt")
    # lr ~ 0: the fine-tune's weights are the initial checkpoint's, not a fresh random init
    for k, v in a["state_dict"].items():
        if v.dtype.is_floating_point and "running_" not in k:  # BatchNorm statistics move at any lr
            assert torch.allclose(v, b["state_dict"][k], atol=1e-6), k
    assert b["train_config"]["init_weights"]["path"].endswith("last.pt")
    wider = _tiny_cfg(epochs=1, steps_per_epoch=1, init_weights=str(tmp_path / "a" / "last.pt"))
    wider.model.nb_filter = [8, 16, 32]
    with pytest.raises(ConfigError, match="different model"):
        train(wider, data, tmp_path / "c", progress=False)
    with pytest.raises(InputError, match="init_weights"):
        train(_tiny_cfg(epochs=1, steps_per_epoch=1, init_weights="no_such.pt"), data, tmp_path / "d", progress=False)


def test_init_partial_grows_a_deeper_dnanet_whose_shared_nodes_compute_what_they_did(tmp_path):
    import torch

    from levee_inspect.models.dnanet import build_from_arch
    from levee_inspect.models.weights_io import load_checkpoint
    from levee_inspect.training.train_seg import load_matching

    data = tmp_path / "data"
    _sim_dataset(data, n=6)
    train(_tiny_cfg(epochs=1, steps_per_epoch=2), data, tmp_path / "a", progress=False)
    a = load_checkpoint(tmp_path / "a" / "last.pt")
    deeper = _tiny_cfg(epochs=1, steps_per_epoch=1, init_weights=str(tmp_path / "a" / "last.pt"))
    deeper.model.nb_filter = [4, 8, 8, 16]
    deeper.model.num_blocks = [1, 1, 1]
    with pytest.raises(ConfigError, match="different model"):  # only with init_partial
        train(deeper, data, tmp_path / "x", progress=False)
    deeper.training.init_partial = True
    train(deeper, data, tmp_path / "b", progress=False)
    info = load_checkpoint(tmp_path / "b" / "last.pt")["train_config"]["init_weights"]
    assert info["partial"] and info["loaded_tensors"] > 0 and info["fresh_tensors"] > 0
    # every node X^{i,j} of the 3-level net (i + j <= 2) computes the same features inside the 4-level one
    m3, m4 = build_from_arch(a["arch"]).eval(), build_from_arch(load_checkpoint(tmp_path / "b" / "last.pt")["arch"]).eval()
    m3.load_state_dict(a["state_dict"])
    loaded, fresh = load_matching(m4, a["state_dict"])
    assert "nodes.0_2.conv1.weight" in loaded and "nodes.0_3.conv1.weight" in fresh and "fpf_fuse.conv1.weight" in fresh
    feats: dict = {3: {}, 4: {}}
    for lv, m in ((3, m3), (4, m4)):
        for name, node in m.nodes.items():
            node.register_forward_hook(lambda _m, _i, out, lv=lv, name=name: feats[lv].__setitem__(name, out))
    x = torch.rand(2, 1, 32, 32)
    with torch.no_grad():
        m3(x)
        m4(x)
    assert set(feats[3]) == {"0_0", "1_0", "2_0", "0_1", "1_1", "0_2"}
    for name, f in feats[3].items():
        assert torch.allclose(f, feats[4][name], atol=1e-5), name


def test_area_masks_keep_a_thin_trickle_that_nearest_neighbour_erases():
    """At input_scale 0.25 nearest neighbour keeps every 4th row: a 2 px wide trickle on rows 201-202
    vanishes from the target while the area-resized image still shows it (AugmentConfig.mask_coverage)."""
    from levee_inspect.training.seg_data import resize_mask

    mask = np.zeros((512, 640), np.uint8)
    mask[201:203, 100:400] = 1  # 2 px wide, 300 px long
    valid = np.ones_like(mask)
    near, _ = resize_mask(mask, valid, (160, 128), None)
    area, v = resize_mask(mask, valid, (160, 128), 0.25)
    assert near.sum() == 0
    assert area.sum() == 75 and set(np.nonzero(area)[0]) == {50}  # one row of cells, 300 / 4 long
    assert v.all()
    # a large region keeps its area within one cell ring; ignore pixels covering most of a cell make it invalid
    big = np.zeros((512, 640), np.uint8)
    big[100:300, 200:400] = 1
    ign = np.ones_like(big)
    ign[0:40, 0:40] = 0
    a, v2 = resize_mask(big, ign, (160, 128), 0.25)
    assert a.sum() == 50 * 50 and (~v2.astype(bool)).sum() == 100
    with pytest.raises(ConfigError, match="mask_coverage"):
        AugmentConfig(mask_coverage=1.5)


def test_object_recall_loss_counts_a_missed_trickle_as_much_as_a_missed_seep():
    """With a 40x40 seep found and a 20 px trickle missed, DNA-Net's soft IoU barely moves (20 of 1620
    target pixels) while the object-balanced term is 0.5 (one of two objects missed)."""
    import torch

    from levee_inspect.training.losses import (
        deep_supervision_loss,
        object_recall_loss,
        object_weights,
        soft_iou_loss,
    )

    m = np.zeros((1, 64, 64), np.uint8)
    m[0, 5:45, 5:45] = 1
    m[0, 60, 10:30] = 1
    w = object_weights(m)
    assert np.isclose(w.sum(), 2.0) and np.isclose(w[0, 10, 10], 1 / 1600) and np.isclose(w[0, 60, 15], 1 / 20)
    logit = torch.full((1, 1, 64, 64), -12.0)
    logit[0, 0, 5:45, 5:45] = 12.0
    y = torch.from_numpy(m)[:, None].float()
    wt = torch.from_numpy(w)[:, None]
    assert float(soft_iou_loss(logit, y)) < 0.02
    assert abs(float(object_recall_loss(logit, wt)) - 0.5) < 1e-3
    both = deep_supervision_loss([logit, logit], y, object_weights=wt, object_lambda=1.0)
    assert abs(float(both) - float(soft_iou_loss(logit, y)) - 0.5) < 1e-3
    # an ignored object leaves the term; a batch without objects gives 0 and still back-propagates
    v = torch.ones_like(y)
    v[0, 0, 60] = 0
    assert float(object_recall_loss(logit, wt, v)) < 1e-3
    z = torch.zeros((1, 1, 8, 8), requires_grad=True)
    out = object_recall_loss(z, torch.zeros((1, 1, 8, 8)))
    out.backward()
    assert float(out.detach()) == 0.0 and z.grad is not None


def test_fine_head_starts_from_a_plain_checkpoint_and_trains(tmp_path):
    """model.fine_factor with init_partial: every tensor of the U comes from the plain checkpoint, only the
    fine head's are fresh, the checkpoint's arch names the head, and the trained head changes the output."""
    import torch

    from levee_inspect.models.dnanet import build_from_arch
    from levee_inspect.models.weights_io import load_checkpoint

    data = tmp_path / "data"
    _sim_dataset(data, n=6)
    train(_tiny_cfg(epochs=1, steps_per_epoch=2), data, tmp_path / "a", progress=False)
    a = load_checkpoint(tmp_path / "a" / "last.pt")
    assert "fine_factor" not in a["arch"]  # plain DNA-Net checkpoints keep their arch dict
    fine = _tiny_cfg(epochs=1, steps_per_epoch=3, init_weights=str(tmp_path / "a" / "last.pt"), init_partial=True)
    fine.model.fine_factor = 2
    fine.model.fine_width = 3
    train(fine, data, tmp_path / "b", progress=False)
    b = load_checkpoint(tmp_path / "b" / "last.pt")
    assert b["arch"]["fine_factor"] == 2 and b["arch"]["fine_width"] == 3
    info = b["train_config"]["init_weights"]
    assert info["loaded_tensors"] == len(a["state_dict"])
    model = build_from_arch(b["arch"])
    model.load_state_dict(b["state_dict"])
    fresh = [k for k in model.state_dict() if k not in a["state_dict"]]
    assert fresh and all(k.startswith("fine_") for k in fresh)
    assert info["fresh_tensors"] == len(fresh)
    assert torch.count_nonzero(b["state_dict"]["fine_head.weight"]) > 0  # the zero init moved
