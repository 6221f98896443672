"""Segmentation datasets (SIRST layout and the simulator's layout) and training augmentation.

Public API
----------
SegDataset(root, split=None, role="train")          one (image, mask) per id, native size
    layout "sirst": ROOT/images/<id>.png (8-bit, any mode -> grey), ROOT/masks/<id>.png or <id>_pixels0.png
        (NUAA-SIRST naming); ROOT/masks_v2_corrections/<mask name> wins when present (NUAA-SIRST's
        Misc_111 v1 mask has the wrong size; SIRST-v2 fixed it). Default splits: idx_427/{trainval,test}.txt,
        50_50/{train,test}.txt, split/{train,test}.txt, {train,test}.txt.
    layout "sim": ROOT/images/<id>.tif uint16 FLIR radiometric TIFF, T_C = counts * scale + offset_c with
        scale/offset_c from the ImageDescription JSON {"radiometric": {"scale", "offset_c"}} (or top level),
        else 0.04 / -273.15; ROOT/masks/<id>.png 0/255; ROOT/split/{train,test}.txt; optional
        ROOT/samples.csv (id, season | polarity): winter samples are enhanced with polarity "warm".
    ds.ids, len(ds), ds.load_raw(i) -> (raw, mask (H, W) bool)  raw: (H, W) uint8 (sirst) or float32 deg C (sim)
    ds.load(i) -> (image (H, W) uint8 enhanced, mask (H, W) bool)   sim frames use the pipeline default
        enhancement (imaging.enhance: percentile limits; polarity cold, or warm for winter samples).
read_radiometric_tiff(path) -> (H, W) float32 deg C
resolve_split(root, split, role) -> Path
    ds.load_ignore(i) -> (H, W) bool or None: ROOT/ignore/<id>.png (0/255) when present, pixels left out of
        the loss and the metrics (the simulator writes it beside masks/).
    Default splits per role: train, val (split/val.txt, idx_427/val.txt), test.
AugmentConfig, Augmenter(ds, cfg, cache_dir=None)   random scale, pad/crop (or the whole frame), flips,
    thermal contrast jitter, positive-aware crops ->
    sample(i, rng) -> (image (h, w) uint8, mask (h, w) bool, valid (h, w) bool)   (valid = not ignored, not pad)
    Frames are decoded once into a FrameStore: the default-enhanced uint8 frame (what inference sees), and
    for radiometric frames the float32 deg C frame plus a table of its low/high percentiles (the jittered
    stretch needs no sort); memory-mapped .npy files when cache_dir is given, in memory otherwise.
BatchLoader(aug, batch_size, seed)   batches(epoch, order, start_step, steps) -> iterator of
    (step, images (B, h, w) uint8, masks (B, h, w) bool, valid (B, h, w) bool), built by a background
    thread ahead of the consumer (numpy/OpenCV release the GIL: it runs beside the training step). Batch s
    of epoch e draws from numpy default_rng([seed, e, s]) only, so a run resumed at any step repeats
    the interrupted one exactly.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from levee_inspect.errors import ConfigError, FrameSkip, InputError
from levee_inspect.imaging.enhance import DEFAULT_HIGH_PCT, DEFAULT_LOW_PCT, enhance

_DEFAULT_SPLITS = {
    "train": ["split/train.txt", "idx_427/trainval.txt", "50_50/train.txt", "train.txt"],
    "val": ["split/val.txt", "idx_427/val.txt", "val.txt"],
    "test": ["split/test.txt", "idx_427/test.txt", "50_50/test.txt", "test.txt"],
}


def resolve_split(root: Path, split: str | Path | None, role: str) -> Path:
    """Split file: an explicit path (absolute, or relative to cwd, or to root), else the layout default."""
    root = Path(root)
    if split is not None:
        for cand in (Path(split), root / split):
            if cand.is_file():
                return cand
        raise InputError("split file not found", path=split, hint=f"give a path or a name relative to {root}")
    for rel in _DEFAULT_SPLITS[role]:
        if (root / rel).is_file():
            return root / rel
    raise InputError(
        f"no {role} split file found", path=root, hint=f"expected one of {_DEFAULT_SPLITS[role]} or pass --split"
    )


def _read_ids(split_file: Path) -> list[str]:
    ids = []
    for line in split_file.read_text().splitlines():
        s = line.strip()
        if not s or s.startswith("#"):
            continue
        ids.append(Path(s).stem if s.lower().endswith((".png", ".tif", ".tiff", ".jpg")) else s)
    if not ids:
        raise InputError("split file lists no ids", path=split_file)
    return ids


def read_radiometric_tiff(path: str | Path) -> np.ndarray:
    """uint16 FLIR radiometric TIFF -> (H, W) float32 deg C (scale/offset from ImageDescription JSON if any)."""
    import tifffile

    with tifffile.TiffFile(str(path)) as tif:
        page = tif.pages[0]
        counts = page.asarray()
        desc = page.description or ""
    if counts.ndim != 2 or counts.dtype != np.uint16:
        raise FrameSkip(f"expected a 2-D uint16 radiometric TIFF, got {counts.dtype} {counts.shape}", path=path)
    scale, offset_c = 0.04, -273.15
    if desc.strip().startswith("{"):
        try:
            meta = json.loads(desc)
        except json.JSONDecodeError:
            meta = {}
        rad = meta.get("radiometric", meta) if isinstance(meta, dict) else {}
        if isinstance(rad, dict) and "scale" in rad and "offset_c" in rad:
            scale, offset_c = float(rad["scale"]), float(rad["offset_c"])
    return (counts.astype(np.float32) * np.float32(scale) + np.float32(offset_c)).astype(np.float32)


def _read_grey(path: Path) -> np.ndarray:
    from PIL import Image

    with Image.open(path) as im:
        # Convert any mode (RGB, RGBA, P, L) to one grey channel, as SOURCE.md advises.
        return np.asarray(im.convert("L"), dtype=np.uint8)


class SegDataset:
    """Images + binary masks listed by a split file; see the module docstring for the layouts."""

    def __init__(self, root: str | Path, split: str | Path | None = None, role: str = "train"):
        self.root = Path(root)
        if not (self.root / "images").is_dir() or not (self.root / "masks").is_dir():
            raise InputError("not a segmentation dataset (needs images/ and masks/)", path=self.root)
        self.split_file = resolve_split(self.root, split, role)
        self.ids = _read_ids(self.split_file)
        first = self.ids[0]
        if (self.root / "images" / f"{first}.tif").is_file() or (self.root / "images" / f"{first}.tiff").is_file():
            self.layout = "sim"
        else:
            self.layout = "sirst"
        for i in self.ids:
            self._image_path(i)  # fail early and by name on a missing file
            self._mask_path(i)
        self.polarity = self._read_polarities()

    def _read_polarities(self) -> dict[str, str]:
        """id -> "cold" | "warm" from ROOT/samples.csv (column polarity, or season: winter -> warm).

        Hazards are colder than their surroundings in summer but warmer in winter (groundwater under
        frozen ground); the pipeline sets the polarity per flight, the simulator records it per sample.
        """
        import csv

        path = self.root / "samples.csv"
        if self.layout != "sim" or not path.is_file():
            return {}
        out = {}
        with open(path, newline="") as fh:
            for row in csv.DictReader(fh):
                pol = (row.get("polarity") or "").strip()
                if pol not in ("cold", "warm"):
                    pol = "warm" if (row.get("season") or "").strip() == "winter" else "cold"
                if row.get("id"):
                    out[row["id"].strip()] = pol
        return out

    def polarity_of(self, index: int) -> str:
        return self.polarity.get(self.ids[index], "cold")

    def __len__(self) -> int:
        return len(self.ids)

    def _image_path(self, id_: str) -> Path:
        exts = (".tif", ".tiff") if self.layout == "sim" else (".png", ".jpg", ".bmp")
        for ext in exts:
            p = self.root / "images" / f"{id_}{ext}"
            if p.is_file():
                return p
        raise InputError(f"image for id {id_!r} not found", path=self.root / "images", hint=f"listed in {self.split_file}")

    def _mask_path(self, id_: str) -> Path:
        for name in (f"{id_}_pixels0.png", f"{id_}.png"):
            fixed = self.root / "masks_v2_corrections" / name
            if fixed.is_file():
                return fixed
            p = self.root / "masks" / name
            if p.is_file():
                return p
        raise InputError(f"mask for id {id_!r} not found", path=self.root / "masks", hint=f"listed in {self.split_file}")

    def load_raw(self, index: int) -> tuple[np.ndarray, np.ndarray]:
        id_ = self.ids[index]
        ipath = self._image_path(id_)
        raw = read_radiometric_tiff(ipath) if self.layout == "sim" else _read_grey(ipath)
        mask = _read_grey(self._mask_path(id_)) > 127
        if mask.shape != raw.shape:
            raise FrameSkip(f"mask {mask.shape} and image {raw.shape} sizes differ", path=ipath)
        return raw, mask

    def load(self, index: int) -> tuple[np.ndarray, np.ndarray]:
        raw, mask = self.load_raw(index)
        return to_uint8(raw, polarity=self.polarity_of(index)), mask

    def ignore_path(self, index: int) -> Path | None:
        p = self.root / "ignore" / f"{self.ids[index]}.png"
        return p if p.is_file() else None

    def load_ignore(self, index: int, shape: tuple[int, int] | None = None) -> np.ndarray | None:
        """(H, W) bool of pixels left out of the loss and the metrics (ROOT/ignore/<id>.png > 127), or None."""
        p = self.ignore_path(index)
        if p is None:
            return None
        ign = _read_grey(p) > 127
        if shape is not None and ign.shape != tuple(shape):
            raise FrameSkip(f"ignore mask {ign.shape} and image {tuple(shape)} sizes differ", path=p)
        return ign


def to_uint8(
    raw: np.ndarray, low_pct: float = DEFAULT_LOW_PCT, high_pct: float = DEFAULT_HIGH_PCT, polarity: str = "cold"
) -> np.ndarray:
    """uint8 passes through; float deg C gets the pipeline enhancement (percentile limits, polarity)."""
    if raw.dtype == np.uint8:
        return raw
    return enhance(raw, method="percentile", polarity=polarity, low_pct=low_pct, high_pct=high_pct)


@dataclass
class AugmentConfig:
    crop_size: int = 256  # 0: the whole frame at base_scale (every frame of the dataset must share its size)
    scale_min: float = 0.5
    scale_max: float = 2.0
    hflip: bool = True
    vflip: bool = True
    # Thermal contrast jitter: radiometric frames get random stretch percentiles, 8-bit frames a random
    # gain/offset/gamma; both mimic frames that the enhancement stretched differently.
    contrast_jitter: float = 0.5
    low_pct_range: tuple[float, float] = (0.0, 3.0)
    high_pct_range: tuple[float, float] = (97.0, 100.0)
    base_scale: float = 1.0  # multiplies the random scale (training at a reduced input_scale)
    # Positive-aware sampling: with this probability a crop is placed so that it holds a random target
    # pixel (targets are rare: NUAA-SIRST's are 0.06 % of the pixels); the others are placed uniformly.
    pos_fraction: float = 0.0
    # How a mask is brought to a reduced scale. None: nearest neighbour (the recipes before 2026-12-21),
    # which keeps one full-resolution pixel in 1/s^2: at input_scale 0.25 a 1-3 px wide leakage trickle
    # keeps a scattered fraction of its pixels, or none, while INTER_AREA keeps it visible in the image.
    # A number c: the mask is area-averaged like the image and a cell is a target where targets cover at
    # least c of it (a cell is valid where ignore pixels cover less than half of it).
    mask_coverage: float | None = None

    def __post_init__(self):
        if (self.crop_size != 0 and self.crop_size < 16) or not (0 < self.scale_min <= self.scale_max):
            raise ConfigError("bad augmentation: crop_size 0 (whole frame) or >= 16, and 0 < scale_min <= scale_max")
        if not 0.0 <= self.pos_fraction <= 1.0:
            raise ConfigError("bad augmentation: pos_fraction must be in [0, 1]")
        if self.mask_coverage is not None and not 0.0 < self.mask_coverage <= 1.0:
            raise ConfigError("bad augmentation: mask_coverage must be in (0, 1] or null")


# Stretch limits of the contrast jitter come from a per-frame table of percentiles (0.1-point steps),
# interpolated: no sort of the frame per sample.
_PCT_GRID = np.round(np.concatenate([np.linspace(0.0, 3.0, 31), np.linspace(97.0, 100.0, 31)]), 6)


class FrameStore:
    """Each frame of a SegDataset decoded once: the default-enhanced uint8 frame, the mask, the ignore mask,
    and for radiometric frames the float32 deg C frame and its percentile table (for the jitter).

    cache_dir: arrays are written there as .npy once and memory-mapped afterwards (shared by processes and
    runs, and out of the Python heap); None keeps them in memory.
    """

    def __init__(self, ds: SegDataset, cache_dir: str | Path | None = None):
        self.ds = ds
        self._mem: dict[int, dict] = {}
        self.cache_dir = None
        if cache_dir is not None:
            import hashlib

            key = hashlib.sha1(str(ds.root.resolve()).encode()).hexdigest()[:12]
            self.cache_dir = Path(cache_dir) / key
            self.cache_dir.mkdir(parents=True, exist_ok=True)

    def _decode(self, i: int) -> dict:
        raw, mask = self.ds.load_raw(i)
        ign = self.ds.load_ignore(i, mask.shape)
        rec = {"u8": to_uint8(raw, polarity=self.ds.polarity_of(i)), "mask": mask.astype(np.uint8),
               "ignore": None if ign is None else ign.astype(np.uint8)}
        if raw.dtype != np.uint8:
            finite = raw[np.isfinite(raw)]
            rec["raw"] = raw.astype(np.float32)
            rec["pct"] = (np.percentile(finite, _PCT_GRID) if finite.size else np.full(_PCT_GRID.shape, np.nan)).astype(np.float64)
        return rec

    def get(self, i: int) -> dict:
        if i in self._mem:
            return self._mem[i]
        if self.cache_dir is None:
            rec = self._decode(i)
        else:
            stem = self.cache_dir / self.ds.ids[i]
            done = Path(f"{stem}.done")
            if not done.is_file():
                rec = self._decode(i)
                for k, v in rec.items():
                    if v is not None:
                        np.save(f"{stem}.{k}.npy", v)
                done.write_text(",".join(k for k, v in rec.items() if v is not None))
            keys = done.read_text().split(",")
            rec = {k: (np.load(f"{stem}.{k}.npy", mmap_mode="r") if k in keys else None)
                   for k in ("u8", "mask", "ignore", "raw", "pct")}
        self._mem[i] = rec
        return rec


class Augmenter:
    """Random training views of a SegDataset: (h, w) uint8 image, bool mask, bool valid (see module doc)."""

    def __init__(self, ds: SegDataset, cfg: AugmentConfig, cache_dir: str | Path | None = None):
        self.ds = ds
        self.cfg = cfg
        self.store = FrameStore(ds, cache_dir)
        self.out_hw: tuple[int, int] | None = None
        if cfg.crop_size == 0:
            shapes = {self.store.get(i)["u8"].shape for i in range(len(ds))}
            if len(shapes) != 1:
                raise ConfigError(f"crop_size 0 (whole frame) needs frames of one size; {ds.root} has {len(shapes)} sizes",
                                  hint="set training.crop_size to a crop in pixels")
            h, w = shapes.pop()
            self.out_hw = (max(int(round(h * cfg.base_scale)), 16), max(int(round(w * cfg.base_scale)), 16))
        else:
            self.out_hw = (cfg.crop_size, cfg.crop_size)

    def __len__(self) -> int:
        return len(self.ds)

    def _image(self, i: int, rec: dict, rng: np.random.Generator) -> np.ndarray:
        cfg = self.cfg
        jitter = rng.random() < cfg.contrast_jitter
        if rec.get("raw") is not None:
            if not jitter:
                return np.asarray(rec["u8"])
            lo = float(np.interp(rng.uniform(*cfg.low_pct_range), _PCT_GRID, rec["pct"]))
            hi = float(np.interp(rng.uniform(*cfg.high_pct_range), _PCT_GRID, rec["pct"]))
            return enhance(np.asarray(rec["raw"]), method="flight", flight_range_c=(lo, hi), polarity=self.ds.polarity_of(i))
        img = np.asarray(rec["u8"])
        if jitter:
            gain = rng.uniform(0.7, 1.3)
            bias = rng.uniform(-20, 20)
            gamma = rng.uniform(0.8, 1.25)
            lut = np.clip((np.arange(256, dtype=np.float32) / 255.0) ** gamma * 255.0 * gain + bias, 0, 255)
            img = np.rint(lut).astype(np.uint8)[img]
        return img

    def sample(self, i: int, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        import cv2

        cfg = self.cfg
        rec = self.store.get(i)
        img = self._image(i, rec, rng)
        mask = np.asarray(rec["mask"])
        valid = np.ones(mask.shape, np.uint8) if rec["ignore"] is None else (1 - np.asarray(rec["ignore"]))
        s = rng.uniform(cfg.scale_min, cfg.scale_max) * cfg.base_scale
        h, w = img.shape
        nh, nw = max(int(round(h * s)), 1), max(int(round(w * s)), 1)
        img = cv2.resize(img, (nw, nh), interpolation=cv2.INTER_AREA if s < 1 else cv2.INTER_LINEAR)
        m, v = resize_mask(mask, valid, (nw, nh), cfg.mask_coverage if s < 1 else None)
        ch, cw = self.out_hw
        if nh < ch or nw < cw:
            ph, pw = max(ch - nh, 0), max(cw - nw, 0)
            img = np.pad(img, ((0, ph), (0, pw)))
            m = np.pad(m, ((0, ph), (0, pw)))
            v = np.pad(v, ((0, ph), (0, pw)))  # padding is not a frame pixel: left out of the loss
            nh, nw = img.shape
        y0, x0 = int(rng.integers(0, nh - ch + 1)), int(rng.integers(0, nw - cw + 1))
        if cfg.pos_fraction > 0 and rng.random() < cfg.pos_fraction:
            ys, xs = np.nonzero(m)
            if len(ys):
                k = int(rng.integers(len(ys)))
                # a window holding pixel (ys[k], xs[k]) at a random place inside it
                y0 = int(np.clip(ys[k] - rng.integers(0, ch), 0, nh - ch))
                x0 = int(np.clip(xs[k] - rng.integers(0, cw), 0, nw - cw))
        img = img[y0 : y0 + ch, x0 : x0 + cw]
        m = m[y0 : y0 + ch, x0 : x0 + cw]
        v = v[y0 : y0 + ch, x0 : x0 + cw]
        if cfg.hflip and rng.random() < 0.5:
            img, m, v = img[:, ::-1], m[:, ::-1], v[:, ::-1]
        if cfg.vflip and rng.random() < 0.5:
            img, m, v = img[::-1], m[::-1], v[::-1]
        return np.ascontiguousarray(img), np.ascontiguousarray(m) > 0, np.ascontiguousarray(v) > 0


def resize_mask(mask: np.ndarray, valid: np.ndarray, size_wh: tuple[int, int],
                coverage: float | None) -> tuple[np.ndarray, np.ndarray]:
    """Target and valid masks (uint8 {0, 1}) at size_wh = (w, h): nearest neighbour (coverage None), or
    area-averaged with a target where target pixels cover at least `coverage` of the cell and valid where
    ignore pixels cover less than half of it (AugmentConfig.mask_coverage)."""
    import cv2

    if coverage is None:
        return (cv2.resize(mask, size_wh, interpolation=cv2.INTER_NEAREST),
                cv2.resize(valid, size_wh, interpolation=cv2.INTER_NEAREST))
    mf = cv2.resize((np.asarray(mask) > 0).astype(np.float32), size_wh, interpolation=cv2.INTER_AREA)
    vf = cv2.resize(np.asarray(valid, dtype=np.float32), size_wh, interpolation=cv2.INTER_AREA)
    return (mf >= coverage - 1e-6).astype(np.uint8), (vf > 0.5).astype(np.uint8)


class BatchLoader:
    """Training batches built one ahead by a background thread; see the module docstring."""

    def __init__(self, aug: Augmenter, batch_size: int, seed: int, prefetch: int = 2):
        self.aug = aug
        self.batch_size = int(batch_size)
        self.seed = int(seed)
        self.prefetch = max(int(prefetch), 0)

    def make(self, epoch: int, order: np.ndarray, step: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        rng = np.random.default_rng([self.seed, epoch, step])
        idx = order[step * self.batch_size : (step + 1) * self.batch_size]
        parts = [self.aug.sample(int(i), rng) for i in idx]
        return tuple(np.stack([p[k] for p in parts]) for k in range(3))  # type: ignore[return-value]

    def batches(self, epoch: int, order: np.ndarray, start_step: int, steps: int):
        if self.prefetch == 0:
            for s in range(start_step, steps):
                yield (s, *self.make(epoch, order, s))
            return
        import queue
        import threading

        q: queue.Queue = queue.Queue(maxsize=self.prefetch)
        stop = threading.Event()

        def work():
            try:
                for s in range(start_step, steps):
                    if stop.is_set():
                        return
                    q.put((s, *self.make(epoch, order, s)))
            except BaseException as exc:  # noqa: BLE001 - handed to the consumer, raised there
                q.put(exc)
                return
            q.put(None)

        t = threading.Thread(target=work, daemon=True, name="seg-batches")
        t.start()
        try:
            while True:
                item = q.get()
                if item is None:
                    return
                if isinstance(item, BaseException):
                    raise item
                yield item
        finally:
            stop.set()
            while t.is_alive():
                try:
                    q.get_nowait()
                except queue.Empty:
                    t.join(0.05)
