"""`levee-inspect evaluate RUN_DIR --truth FLIGHT_DIR/truth [--json]`: judge a run against simulator truth.

Reads RUN_DIR/hazards.geojson (required), RUN_DIR/run.json (for the funnel; optional) and
RUN_DIR/masks/<stem>.png (predicted masks; optional), and TRUTH/hazards.geojson + TRUTH/masks/.
Prints a table; with --json the last stdout line is one JSON object with the keys
recall, precision, f1, n_areas, n_truth_hazards, matched_decoys, geo_err_median_m, geo_err_p95_m,
funnel, mask_iou, mask_pd, mask_fa_e6 (plus precision_unique, duplicates, per_class).
Definitions: levee_inspect/training/hazard_metrics.py and docs/outputs.md.
"""

from __future__ import annotations

import json
from pathlib import Path

import click

from levee_inspect.errors import ConfigError, InputError


def _f(v, nd: int = 3) -> str:
    return "n/a" if v is None else (f"{v:.{nd}f}" if isinstance(v, float) else str(v))


@click.command("evaluate")
@click.argument("run_dir", type=click.Path(file_okay=False, path_type=Path))
@click.option("--truth", "truth_dir", required=True, type=click.Path(file_okay=False, path_type=Path),
              help="The flight's truth folder (hazards.geojson, masks/).")
@click.option("--buffer-m", default=1.0, show_default=True, type=float,
              help="An area matches a truth object when its point is within this distance of the polygon.")
@click.option("--crs", default=None, help="Projected CRS to measure in (default: the areas' crs).")
@click.option("--mask-truth", default="masks", show_default=True, type=click.Choice(["masks", "cold_masks"]),
              help="Truth masks to score RUN_DIR/masks against: hazards only, or every cold region.")
@click.option("--out", "out_path", default=None, type=click.Path(dir_okay=False, path_type=Path),
              help="Also write the full result (per-area matches included) to this JSON file.")
@click.option("--all-truth", is_flag=True,
              help="Count every truth hazard in recall, also those no thermal frame saw (default: only those in view).")
@click.option("--json", "as_json", is_flag=True, help="Print one JSON object as the last line.")
def command(run_dir: Path, truth_dir: Path, buffer_m: float, crs: str | None, mask_truth: str,
            out_path: Path | None, all_truth: bool, as_json: bool) -> None:
    """Hazard-level recall / precision / geolocation error of a run against truth."""
    from levee_inspect.io.hazards import read_geojson
    from levee_inspect.training.hazard_metrics import evaluate_run, funnel, mask_metrics

    if buffer_m < 0:
        raise ConfigError(f"--buffer-m must be >= 0, got {buffer_m}")
    if not run_dir.is_dir():
        raise InputError("run folder not found", path=run_dir, hint="pass the folder `levee-inspect run` wrote")
    hz = run_dir / "hazards.geojson"
    if not hz.is_file():
        raise InputError("hazards.geojson not found", path=hz, hint="did the export stage run?")
    try:
        areas = read_geojson(hz)
    except (ValueError, KeyError, TypeError) as exc:
        raise InputError(f"not a levee_inspect hazards file ({exc})", path=hz) from exc

    from levee_inspect.training.hazard_metrics import hazards_in_view

    in_view = hazards_in_view(truth_dir.parent) if all_truth is False else None
    res = evaluate_run(areas, truth_dir / "hazards.geojson", buffer_m=buffer_m, crs=crs, in_view=in_view)

    run_json = run_dir / "run.json"
    fun = funnel(run_json) if run_json.is_file() else None

    mres = None
    pred_dir = run_dir / "masks"
    tmask = truth_dir / mask_truth
    if pred_dir.is_dir() and tmask.is_dir():
        mres = mask_metrics(pred_dir, tmask)

    summary = {
        "recall": res["recall"],
        "precision": res["precision"],
        "f1": res["f1"],
        "n_areas": res["n_areas"],
        "n_truth_hazards": res["n_truth_hazards"],
        "n_truth_hazards_out_of_view": res["n_truth_hazards_out_of_view"],
        "matched_decoys": res["matched_decoys"],
        "geo_err_median_m": res["geo_err_median_m"],
        "geo_err_p95_m": res["geo_err_p95_m"],
        "geo_err_to_polygon_median_m": res["geo_err_to_polygon_median_m"],
        "geo_err_small_median_m": res["geo_err_small_median_m"],
        "funnel": fun,
        "mask_iou": mres["iou"] if mres else None,
        "mask_pd": mres["pd"] if mres else None,
        "mask_fa_e6": mres["fa_e6"] if mres else None,
        "precision_unique": res["precision_unique"],
        "duplicates": res["duplicates"],
        "n_areas_unmatched": res["n_areas_unmatched"],
        "per_class": res["per_class"],
        "buffer_m": buffer_m,
        "crs": res["crs"],
    }

    lines = [
        f"run        {run_dir}",
        f"truth      {truth_dir}   (buffer {buffer_m:g} m, measured in {res['crs']})",
        f"areas      {res['n_areas']}   truth hazards in view {res['n_truth_hazards']}"
        f" (+{res['n_truth_hazards_out_of_view']} out of view)   decoys {res['n_truth_decoys']}",
        f"recall     {_f(res['recall'])}   ({res['n_hazards_found']} of {res['n_truth_hazards']} hazards found)",
        f"precision  {_f(res['precision'])}   ({res['n_areas_on_hazards']} of {res['n_areas']} areas on a hazard;"
        f" unique {_f(res['precision_unique'])}, duplicates {res['duplicates']})",
        f"f1         {_f(res['f1'])}",
        f"decoy hits {res['n_areas_on_decoys']}"
        + (" (" + ", ".join(f"{c} {n}" for c, n in res["matched_decoys"].items()) + ")" if res["matched_decoys"] else "")
        + f"   unmatched areas {res['n_areas_unmatched']}",
        f"geo error  median {_f(res['geo_err_median_m'], 2)} m   p95 {_f(res['geo_err_p95_m'], 2)} m to the object's"
        f" centroid; objects < 4 m2 {_f(res['geo_err_small_median_m'], 2)} m; to the outline {_f(res['geo_err_to_polygon_median_m'], 2)} m",
    ]
    if fun:
        lines.append(f"funnel     {fun['frames']} frames -> {fun['frames_with_detections']} with detections -> "
                     f"{fun['detections']} detections -> {fun['areas']} areas")
    else:
        lines.append("funnel     n/a (no run.json)")
    if mres:
        lines.append(f"masks      IoU {_f(mres['iou'])}   Pd {_f(mres['pd'])}   Fa {_f(mres['fa_e6'], 2)} x1e-6   "
                     f"({mres['n_images']} frames vs truth/{mask_truth}, {mres['n_missing_pred']} without a prediction)")
    else:
        lines.append("masks      n/a (no RUN_DIR/masks or truth masks)")
    lines.append("per class  " + "; ".join(
        f"{c}{'' if v['is_hazard'] else ' (decoy)'}: {v['n_found']}/{v['n_truth']} hit, {v['n_areas']} areas"
        for c, v in res["per_class"].items()) if res["per_class"] else "per class  none")
    for line in lines:
        click.echo(line)

    if out_path is not None:
        from levee_inspect.io.atomic import atomic_write_text

        full = dict(summary, matches=res["matches"], mask=mres)
        atomic_write_text(out_path, json.dumps(full, indent=1, ensure_ascii=False) + "\n")
    if as_json:
        click.echo(json.dumps(summary, ensure_ascii=False, sort_keys=False))
