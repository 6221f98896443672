"""`levee-inspect cache list|clean [--keep-runs N]`."""

from __future__ import annotations

from collections import defaultdict

import click


@click.group("cache")
def command():
    """Inspect or clean the disk cache."""


def _cache(cache_dir):
    from pathlib import Path

    from levee_inspect.cache import Cache, default_cache_dir

    return Cache(Path(cache_dir) if cache_dir else default_cache_dir())


@command.command("list")
@click.option("--cache-dir", type=click.Path(file_okay=False), default=None)
def list_cmd(cache_dir):
    """Entries per stage and their size."""
    c = _cache(cache_dir)
    per = defaultdict(lambda: [0, 0])
    for e in c.entries():
        per[e["stage"]][0] += 1
        per[e["stage"]][1] += e["bytes"]
    click.echo(f"cache {c.root}: {len(c.runs())} run record(s)")
    for stage in sorted(per):
        n, b = per[stage]
        click.echo(f"  {stage:<12} {n:>6} entries {b / 1e6:>10.1f} MB")


@command.command("clean")
@click.option("--cache-dir", type=click.Path(file_okay=False), default=None)
@click.option("--keep-runs", type=click.IntRange(min=0), default=None,
              help="Keep the entries used by the last N runs; without it everything goes.")
def clean_cmd(cache_dir, keep_runs):
    """Remove entries (all, or all but those of the last N runs) and temp debris."""
    c = _cache(cache_dir)
    res = c.clean(keep_runs)
    click.echo(f"removed {res['removed']} entries ({res['freed_bytes'] / 1e6:.1f} MB), kept {res['kept']}")
