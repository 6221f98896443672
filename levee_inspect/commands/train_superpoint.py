"""`levee-inspect train-superpoint --out DIR [-c CONFIG]`: train the cross-modal SuperPoint on CPU.

Writes DIR/superpoint_xmodal.pt (load with levee_inspect.models.superpoint.load_superpoint),
DIR/train_log.jsonl and DIR/recipe.json. Copy the .pt to levee_inspect/models/weights/ to ship it.
"""

from __future__ import annotations

from pathlib import Path

import click

from levee_inspect.errors import ConfigError


@click.command("train-superpoint")
@click.option("--out", "out_dir", required=True, type=click.Path(file_okay=False, path_type=Path), help="Output folder.")
@click.option("-c", "--config", "config_path", type=click.Path(dir_okay=False, path_type=Path), default=None,
              help="YAML training config (default: built-in values, see configs/train/superpoint_xmodal.yaml).")
@click.option("--minutes", type=float, default=None, help="Override the wall-clock training budget.")
@click.option("--synth-dir", type=click.Path(file_okay=False, path_type=Path), default=None,
              help="Output folder of `levee-inspect synth-dataset` (uses DIR/pairs).")
def command(out_dir: Path, config_path: Path | None, minutes: float | None, synth_dir: Path | None) -> None:
    """Train the cross-modal (thermal <-> RGB) SuperPoint-style matcher."""
    import yaml
    from pydantic import ValidationError

    from levee_inspect.training.train_superpoint import TrainConfig, train

    raw: dict = {}
    if config_path is not None:
        if not config_path.is_file():
            raise ConfigError("config file not found", path=config_path)
        raw = yaml.safe_load(config_path.read_text()) or {}
        if not isinstance(raw, dict):
            raise ConfigError("config must be a mapping", path=config_path)
    if minutes is not None:
        raw["minutes"] = minutes
    if synth_dir is not None:
        raw["synth_dir"] = str(synth_dir)
    try:
        cfg = TrainConfig(**raw)
    except ValidationError as exc:
        first = exc.errors()[0]
        key = ".".join(str(p) for p in first["loc"])
        raise ConfigError(f"bad key {key!r}: {first['msg']}", path=config_path) from None
    result = train(cfg, out_dir, log=click.echo)
    click.echo(f"done: {result['steps']} steps in {result['minutes']:.1f} min -> {out_dir / 'superpoint_xmodal.pt'}")
