"""`levee-inspect synth`: write a simulated flight folder with ground truth."""

from __future__ import annotations

import click

from levee_inspect.errors import ConfigError


@click.command(name="synth")
@click.argument("scene", required=False, type=click.Path(dir_okay=False))
@click.option("--preset", type=click.Choice(["sample", "full"]), help="Use configs/scenes/<preset>.yaml.")
@click.option("--out", "out_dir", required=True, type=click.Path(file_okay=False), help="Flight folder to write.")
@click.option("--seed", type=int, default=None, help="Override the scene's seed.")
@click.option("--workers", type=click.IntRange(1), default=1, show_default=True,
              help="Processes for frame rendering (runtime only: output does not depend on it).")
def command(scene: str | None, preset: str | None, out_dir: str, seed: int | None, workers: int) -> None:
    """Simulate SCENE.yaml (or --preset) into OUT: thermal/, rgb/, lidar/, pos/, events/, flight.yaml, truth/."""
    from levee_inspect.synth.scene import load_scene, preset_path
    from levee_inspect.synth.writer import write_flight

    if bool(scene) == bool(preset):
        raise ConfigError("give either SCENE.yaml or --preset sample|full", hint="levee-inspect synth --help")
    path = scene or preset_path(preset)
    cfg = load_scene(path, seed=seed)
    info = write_flight(cfg, out_dir, workers=workers)
    click.echo(" ".join(f"{k}={v}" for k, v in info.items()))
