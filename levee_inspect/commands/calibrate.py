"""`levee-inspect calibrate FLIGHT_DIR -c CONFIG -o RIG.yaml`: estimate the thermal->RGB
extrinsics and the time baseline delta_t_std from a flight's own pairs (paper 3.2.2, 4.1)
and write them, with residual statistics, into a rig file (the flight's rig plus the result)."""

from __future__ import annotations

import json
from pathlib import Path

import click
import yaml

from levee_inspect.commands._common import build_runner, run_options


@click.command("calibrate")
@click.argument("flight_dir", type=click.Path(exists=True, file_okay=False))
@click.option("-o", "--output", "rig_out", required=True, type=click.Path(dir_okay=False),
              help="Rig YAML to write (the flight's rig with the measured extrinsics).")
@run_options
@click.pass_context
def command(ctx, flight_dir, rig_out, **opts):
    """Run the pipeline up to the extrinsics stage and write its result into RIG.yaml."""
    from levee_inspect.errors import ConfigError
    from levee_inspect.io.atomic import atomic_write_text
    from levee_inspect.io.flight import load_flight

    pipe_until = opts.pop("until") or "extrinsics"
    runner = build_runner(flight_dir, until=pipe_until, default_out=False, debug=(ctx.obj or {}).get("debug", False),
                          **opts)
    if "extrinsics" not in runner.pipeline.nodes:
        raise ConfigError(f"pipeline {runner.pipeline.name} has no extrinsics stage")
    runner.run()
    art = runner.artifacts["extrinsics"]
    ext = json.loads((Path(art.path) / "extrinsics.json").read_text())
    flight = load_flight(flight_dir)
    rig = dict(flight.rig)
    rig["extrinsics"] = {
        "H_thermal_to_rgb": ext["H_thermal_to_rgb"],
        "rgb_size": [flight.rgb_cam.width, flight.rgb_cam.height],
        "delta_t_std_s": ext["delta_t_std_s"],
        "method": ext["method"],
        "pairs": [p["frame"] for p in ext["pairs"] if p.get("ok")],
        "residual_px": ext["residual_px"],
        "calibrated_from": str(Path(flight_dir).resolve()),
    }
    text = "# written by levee-inspect calibrate\n" + yaml.safe_dump(rig, sort_keys=False)
    atomic_write_text(rig_out, text)
    res = ext["residual_px"] or {}
    click.echo(f"{ext['method']}: {ext['n_inliers']} inliers over {len(rig['extrinsics']['pairs'])} pairs, "
               f"residual median {res.get('median_px', float('nan')):.2f} px (p95 {res.get('p95_px', float('nan')):.2f}), "
               f"delta_t_std {ext['delta_t_std_s'] * 1e3:.1f} ms -> {rig_out}")
    for f in ext.get("fallbacks", []):
        click.echo(f"  {f['step']}: {'; '.join(f.get('reasons', []))}")
