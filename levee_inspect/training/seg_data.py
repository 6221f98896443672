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
AugmentConfig, Augmenter(ds, cfg, seed)   random scale, pad/crop, flips, thermal contrast jitter ->
    __getitem__(i, rng) -> (image (crop, crop) uint8, mask (crop, crop) bool)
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


def to_uint8(
    raw: np.ndarray, low_pct: float = DEFAULT_LOW_PCT, high_pct: float = DEFAULT_HIGH_PCT, polarity: str = "cold"
) -> np.ndarray:
    """uint8 passes through; float deg C gets the pipeline enhancement (percentile limits, polarity)."""
    if raw.dtype == np.uint8:
        return raw
    return enhance(raw, method="percentile", polarity=polarity, low_pct=low_pct, high_pct=high_pct)


@dataclass
class AugmentConfig:
    crop_size: int = 256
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

    def __post_init__(self):
        if self.crop_size < 16 or not (0 < self.scale_min <= self.scale_max):
            raise ConfigError("bad augmentation: crop_size >= 16 and 0 < scale_min <= scale_max required")


class Augmenter:
    """Random training views of a SegDataset: (crop, crop) uint8 image and bool mask."""

    def __init__(self, ds: SegDataset, cfg: AugmentConfig):
        self.ds = ds
        self.cfg = cfg
        self._cache: dict[int, tuple[np.ndarray, np.ndarray]] = {}

    def __len__(self) -> int:
        return len(self.ds)

    def _raw(self, i: int) -> tuple[np.ndarray, np.ndarray]:
        # Datasets here are small (hundreds of frames): decode once.
        if i not in self._cache:
            self._cache[i] = self.ds.load_raw(i)
        return self._cache[i]

    def sample(self, i: int, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
        import cv2

        cfg = self.cfg
        raw, mask = self._raw(i)
        jitter = rng.random() < cfg.contrast_jitter
        if raw.dtype != np.uint8:
            pol = self.ds.polarity_of(i)
            if jitter:
                img = to_uint8(raw, rng.uniform(*cfg.low_pct_range), rng.uniform(*cfg.high_pct_range), pol)
            else:
                img = to_uint8(raw, polarity=pol)
        else:
            img = raw
            if jitter:
                gain = rng.uniform(0.7, 1.3)
                bias = rng.uniform(-20, 20)
                gamma = rng.uniform(0.8, 1.25)
                x = np.clip((img.astype(np.float32) / 255.0) ** gamma * 255.0 * gain + bias, 0, 255)
                img = np.rint(x).astype(np.uint8)
        s = rng.uniform(cfg.scale_min, cfg.scale_max) * cfg.base_scale
        h, w = img.shape
        nh, nw = max(int(round(h * s)), 1), max(int(round(w * s)), 1)
        img = cv2.resize(img, (nw, nh), interpolation=cv2.INTER_LINEAR)
        m = cv2.resize(mask.astype(np.uint8), (nw, nh), interpolation=cv2.INTER_NEAREST).astype(bool)
        c = cfg.crop_size
        if nh < c or nw < c:
            ph, pw = max(c - nh, 0), max(c - nw, 0)
            img = np.pad(img, ((0, ph), (0, pw)))
            m = np.pad(m, ((0, ph), (0, pw)))
            nh, nw = img.shape
        y0 = int(rng.integers(0, nh - c + 1))
        x0 = int(rng.integers(0, nw - c + 1))
        img = img[y0 : y0 + c, x0 : x0 + c]
        m = m[y0 : y0 + c, x0 : x0 + c]
        if cfg.hflip and rng.random() < 0.5:
            img, m = img[:, ::-1], m[:, ::-1]
        if cfg.vflip and rng.random() < 0.5:
            img, m = img[::-1], m[::-1]
        return np.ascontiguousarray(img), np.ascontiguousarray(m)
