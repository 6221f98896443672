import json

import numpy as np
from PIL import Image

from levee_inspect.training.curves import plot_curves, read_log


def test_plot_curves_draws_val_test_and_reference(tmp_path):
    log = tmp_path / "log.jsonl"
    with open(log, "w") as fh:
        for e in range(1, 9):
            rec = {"epoch": e, "step": 10 * e, "loss": 1 - 0.05 * e, "wall_s": 60.0 * e}
            if e % 2 == 0:
                rec["val"] = {"iou": 0.05 * e, "pd": 0.1 * e, "fa_e6": 1e4 / e}
                rec["test"] = {"iou": 0.04 * e, "pd": 0.09 * e, "fa_e6": 2e4 / e}
            fh.write(json.dumps(rec) + "\n")
    assert len(read_log(log)) == 8
    for x in ("step", "wall"):
        png = plot_curves(log, tmp_path / f"c_{x}.png", "t", {"iou": 77.47, "pd": 98.48, "fa_e6": 2.353}, x=x)
        a = np.asarray(Image.open(png).convert("RGB")).astype(int)
        assert a.shape == (480, 1500, 3)
        blue = (abs(a[..., 0] - 31) < 5) & (abs(a[..., 1] - 119) < 5) & (abs(a[..., 2] - 180) < 5)
        grey = (a == 150).all(axis=-1)
        assert blue.sum() > 200 and grey.sum() > 200  # the IoU curves and the published lines are drawn


def test_plot_runs_draws_one_curve_per_run(tmp_path):
    import json

    from PIL import Image

    from levee_inspect.training.curves import plot_runs

    logs = []
    for k, ious in enumerate(([0.2, 0.4, 0.5], [0.1, 0.3])):
        p = tmp_path / f"run{k}.jsonl"
        p.write_text("".join(json.dumps({"epoch": i + 1, "images": 100 * (i + 1), "loss": 0.5,
                                          "val": {"iou": v}}) + "\n" for i, v in enumerate(ious)))
        logs.append((p, f"run {k}"))
    out = plot_runs(logs, tmp_path / "runs.png")
    im = np.asarray(Image.open(out).convert("RGB")).astype(int)
    for color in ((31, 119, 180), (214, 39, 40)):  # each run's colour is drawn
        assert (np.abs(im - np.array(color)).sum(axis=2) < 30).sum() > 50
