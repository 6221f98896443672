"""`levee-inspect config FLIGHT_DIR? -c ...`: print the resolved config (YAML)."""

from __future__ import annotations

import click
import yaml

from levee_inspect.commands._common import DEFAULT_PIPELINE


@click.command("config")
@click.option("-c", "--config", "configs", multiple=True, type=click.Path(dir_okay=False))
@click.option("--pipeline", default=DEFAULT_PIPELINE, show_default=True)
@click.option("--set", "sets", multiple=True, metavar="STAGE.KEY=VALUE")
@click.option("--sources", is_flag=True, help="Also show which file set each value.")
def command(configs, pipeline, sets, sources):
    """Print the config every stage will see, after layering defaults, files and --set."""
    from levee_inspect.config import resolve_config
    from levee_inspect.pipeline import load_pipeline, resolve_pipeline_path

    pipe = load_pipeline(resolve_pipeline_path(pipeline))
    cfg = resolve_config(pipe.config_classes(), list(configs), list(sets), pipeline_name=pipe.name)
    click.echo(f"# pipeline {pipe.name}; config hash {cfg.digest()[:16]}")
    click.echo(yaml.safe_dump(cfg.as_dict(), sort_keys=False).rstrip())
    if sources:
        click.echo("# sources (keys not listed are code defaults)")
        for sid, src in cfg.sources.items():
            for k, origin in src.items():
                click.echo(f"#   {sid}.{k}: {origin}")
