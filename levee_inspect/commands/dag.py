"""`levee-inspect dag PIPELINE`: the stages in run order with their wiring."""

from __future__ import annotations

import click


@click.command("dag")
@click.argument("pipeline")
def command(pipeline):
    """Print PIPELINE's stages (name or path) in run order, with level and inputs."""
    from levee_inspect.pipeline import load_pipeline, resolve_pipeline_path

    pipe = load_pipeline(resolve_pipeline_path(pipeline))
    click.echo(f"pipeline {pipe.name} ({pipe.source})")
    for i, sid in enumerate(pipe.order, 1):
        n = pipe.nodes[sid]
        ins = ", ".join(f"{k}<-{v}" for k, v in n.inputs.items())
        click.echo(f"{i:>2}. {sid:<12} {n.type:<12} {n.cls.level:<6} v{n.cls.version:<4} {ins}")
