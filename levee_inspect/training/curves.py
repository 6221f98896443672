"""Learning curves of a DNA-Net training run (OUT/log.jsonl of training.train_seg) as a PNG, drawn with Pillow.

Public API
----------
read_log(path) -> list of dict (one per epoch, as written by train_seg.train)
plot_curves(log_path, png_path, title="", reference=None, x="step") -> Path
    Three panels over optimiser steps (x="step") or wall-clock hours (x="wall"): training loss; IoU and Pd
    (%) on the validation split (solid) and the test split (dashed); Fa x 1e-6 (log axis). `reference`:
    optional {"iou": %, "pd": %, "fa_e6": value} drawn as grey horizontal lines (a published result).

    python -m levee_inspect.training.curves RUN/log.jsonl OUT.png [--title T] [--x step|wall] \
        [--reference IOU PD FA]
"""

from __future__ import annotations

import argparse
import json
import math
from pathlib import Path

_W, _H = 1500, 480
_PAD_L, _PAD_R, _PAD_T, _PAD_B = 70, 20, 40, 50
_COLORS = {"loss": (40, 40, 40), "iou": (31, 119, 180), "pd": (214, 39, 40), "fa": (44, 160, 44), "ref": (150, 150, 150)}


def read_log(path: str | Path) -> list[dict]:
    return [json.loads(line) for line in Path(path).read_text().splitlines() if line.strip()]


def _panel(draw, box, xs_series, xlim, ylim, title, xlabel, log_y=False, hlines=()):
    from PIL import ImageFont

    font = ImageFont.load_default()
    x0, y0, x1, y1 = box
    draw.rectangle(box, outline=(0, 0, 0))
    draw.text((x0, y0 - 18), title, fill=(0, 0, 0), font=font)
    draw.text(((x0 + x1) // 2 - 20, y1 + 28), xlabel, fill=(0, 0, 0), font=font)
    lo, hi = ylim
    if log_y:
        lo, hi = math.log10(lo), math.log10(hi)

    def px(xv, yv):
        yv = math.log10(max(yv, 10**lo)) if log_y else yv
        fx = (xv - xlim[0]) / max(xlim[1] - xlim[0], 1e-12)
        fy = (yv - lo) / max(hi - lo, 1e-12)
        return x0 + fx * (x1 - x0), y1 - min(max(fy, 0.0), 1.0) * (y1 - y0)

    for k in range(5):  # y ticks
        v = lo + (hi - lo) * k / 4
        _, yy = px(xlim[0], 10**v if log_y else v)
        draw.line([(x0 - 4, yy), (x0, yy)], fill=(0, 0, 0))
        lab = f"{10**v:.0e}" if log_y else f"{v:.3g}"
        draw.text((x0 - 60, yy - 6), lab, fill=(0, 0, 0), font=font)
    for k in range(5):  # x ticks
        v = xlim[0] + (xlim[1] - xlim[0]) * k / 4
        xx, _ = px(v, 10**lo if log_y else lo)
        draw.line([(xx, y1), (xx, y1 + 4)], fill=(0, 0, 0))
        draw.text((xx - 12, y1 + 8), f"{v:.3g}", fill=(0, 0, 0), font=font)
    for value, label in hlines:
        a, b = px(xlim[0], value), px(xlim[1], value)
        for s in range(int(a[0]), int(b[0]), 12):
            draw.line([(s, a[1]), (min(s + 6, b[0]), a[1])], fill=_COLORS["ref"], width=2)
        draw.text((x1 - 150, a[1] - 14), label, fill=_COLORS["ref"], font=font)
    ly = y0 + 6
    for xs, ys, color, dashed, label in xs_series:
        pts = [px(a, b) for a, b in zip(xs, ys, strict=True) if b is not None and not (isinstance(b, float) and math.isnan(b))]
        if len(pts) >= 2:
            if dashed:
                for p, q in zip(pts[:-1], pts[1:], strict=True):
                    draw.line([p, ((p[0] + q[0]) / 2, (p[1] + q[1]) / 2)], fill=color, width=2)
            else:
                draw.line(pts, fill=color, width=2)
        for p in pts:
            draw.ellipse([p[0] - 2, p[1] - 2, p[0] + 2, p[1] + 2], fill=color)
        draw.text((x0 + 8, ly), label + (" (dashed)" if dashed else ""), fill=color, font=font)
        ly += 14


def plot_curves(log_path: str | Path, png_path: str | Path, title: str = "", reference: dict | None = None,
                x: str = "step") -> Path:
    from PIL import Image, ImageDraw

    recs = read_log(log_path)
    if not recs:
        raise ValueError(f"{log_path}: empty log")
    xkey, xlabel = ("step", "optimiser steps") if x == "step" else ("wall_s", "wall-clock hours")
    scale = 1.0 if x == "step" else 1 / 3600.0
    allx = [r.get(xkey, r.get("seconds", 0)) * scale for r in recs]
    xlim = (0.0, max(allx) * 1.02 or 1.0)
    img = Image.new("RGB", (_W, _H), "white")
    draw = ImageDraw.Draw(img)
    if title:
        draw.text((_PAD_L, 8), title, fill=(0, 0, 0))
    pw = (_W - 3 * (_PAD_L + _PAD_R)) // 3
    boxes = [(_PAD_L + k * (pw + _PAD_L + _PAD_R), _PAD_T + 10, _PAD_L + k * (pw + _PAD_L + _PAD_R) + pw, _H - _PAD_B)
             for k in range(3)]
    losses = [r["loss"] for r in recs]
    _panel(draw, boxes[0], [(allx, losses, _COLORS["loss"], False, "training loss (Soft-IoU, mean of heads)")],
           xlim, (min(losses) * 0.98, max(losses) * 1.01), "training loss", xlabel)

    def series(split, key, mult):
        pts = [(a, r[split][key] * mult) for a, r in zip(allx, recs, strict=True) if split in r and r[split]]
        return [p[0] for p in pts], [p[1] for p in pts]

    s2, s3 = [], []
    for split, dashed in (("val", False), ("test", True)):
        xs, ys = series(split, "iou", 100)
        if xs:
            s2.append((xs, ys, _COLORS["iou"], dashed, f"IoU % ({split})"))
        xs, ys = series(split, "pd", 100)
        if xs:
            s2.append((xs, ys, _COLORS["pd"], dashed, f"Pd % ({split})"))
        xs, ys = series(split, "fa_e6", 1)
        if xs:
            s3.append((xs, ys, _COLORS["fa"], dashed, f"Fa x1e-6 ({split})"))
    ref = reference or {}
    h2 = [(ref["iou"], f"published IoU {ref['iou']}")] if "iou" in ref else []
    h2 += [(ref["pd"], f"published Pd {ref['pd']}")] if "pd" in ref else []
    _panel(draw, boxes[1], s2, xlim, (0.0, 100.0), "IoU and Pd (%)", xlabel, hlines=h2)
    fa_vals = [v for s in s3 for v in s[1] if v > 0] + ([ref["fa_e6"]] if "fa_e6" in ref else [])
    fa_lo = 10 ** math.floor(math.log10(min(fa_vals))) if fa_vals else 1.0
    fa_hi = 10 ** math.ceil(math.log10(max(fa_vals))) if fa_vals else 10.0
    h3 = [(ref["fa_e6"], f"published Fa {ref['fa_e6']}")] if "fa_e6" in ref else []
    _panel(draw, boxes[2], s3, xlim, (fa_lo, max(fa_hi, fa_lo * 10)), "false-alarm pixels Fa x1e-6 (log)", xlabel,
           log_y=True, hlines=h3)
    out = Path(png_path)
    out.parent.mkdir(parents=True, exist_ok=True)
    img.save(out)
    return out


_RUN_COLORS = [(31, 119, 180), (214, 39, 40), (44, 160, 44), (148, 103, 189), (255, 127, 14), (23, 190, 207)]


def plot_runs(runs: list[tuple[str | Path, str]], png_path: str | Path, metric: str = "iou", title: str = "") -> Path:
    """Validation `metric` (%) of several runs against training images seen, one panel (data size, lr sweep)."""
    from PIL import Image, ImageDraw

    series, allx = [], [0.0]
    for k, (log, label) in enumerate(runs):
        pts = [(r["images"], 100 * r["val"][metric]) for r in read_log(log) if r.get("val")]
        if pts:
            series.append(([p[0] for p in pts], [p[1] for p in pts], _RUN_COLORS[k % len(_RUN_COLORS)], False, label))
            allx += [p[0] for p in pts]
    img = Image.new("RGB", (_W // 2 + 120, _H), "white")
    draw = ImageDraw.Draw(img)
    if title:
        draw.text((_PAD_L, 8), title, fill=(0, 0, 0))
    box = (_PAD_L + 10, _PAD_T + 10, img.width - _PAD_R, _H - _PAD_B)
    ys = [v for s in series for v in s[1]] or [0.0, 100.0]
    _panel(draw, box, series, (0.0, max(allx) * 1.02 or 1.0), (max(0.0, min(ys) - 5), min(100.0, max(ys) + 5)),
           f"validation {metric} (%)", "training images seen")
    out = Path(png_path)
    out.parent.mkdir(parents=True, exist_ok=True)
    img.save(out)
    return out


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description="plot a DNA-Net training log.jsonl")
    ap.add_argument("log", help="log.jsonl, or several LOG:LABEL with --runs")
    ap.add_argument("png")
    ap.add_argument("--runs", nargs="+", default=None, metavar="LOG:LABEL",
                    help="plot the validation IoU of these runs against images seen instead (first positional: "
                         "the first run)")
    ap.add_argument("--title", default="")
    ap.add_argument("--x", choices=("step", "wall"), default="step")
    ap.add_argument("--reference", nargs=3, type=float, metavar=("IOU", "PD", "FA"), default=None)
    a = ap.parse_args(argv)
    if a.runs is not None:
        specs = [a.log, *a.runs]
        print(plot_runs([(x.split(":", 1)[0], x.split(":", 1)[1] if ":" in x else x) for x in specs], a.png,
                        title=a.title))
        return
    ref = None if a.reference is None else {"iou": a.reference[0], "pd": a.reference[1], "fa_e6": a.reference[2]}
    print(plot_curves(a.log, a.png, a.title, ref, a.x))


if __name__ == "__main__":
    main()
