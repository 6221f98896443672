"""`levee-inspect synth-dataset`: simulated thermal frames + masks + aligned thermal/RGB pairs."""

from __future__ import annotations

import click


@click.command(name="synth-dataset")
@click.option("--out", "out_dir", required=True, type=click.Path(file_okay=False), help="Output folder.")
@click.option("--n", "n", required=True, type=click.IntRange(1), help="Number of samples.")
@click.option("--seed", default=0, show_default=True, type=int, help="Random seed (same seed -> same files).")
@click.option("--no-pairs", is_flag=True, help="Skip the aligned RGB pairs (thermal + masks only, faster).")
@click.option("--sim-version", type=click.IntRange(1, 2), default=2, show_default=True,
              help="2: textured terrain + Vue Pro sensor; 1: the look the shipped DNA-Net was trained on.")
@click.option("--winter-decoys", type=click.IntRange(0), default=0, show_default=True,
              help="Append this many hazard-free winter frames, low and centred on roofs, the road and tree line or the "
                   "levee's crest (ids after the --n mixed ones, which stay as they are without it).")
def command(out_dir: str, n: int, seed: int, no_pairs: bool, sim_version: int, winter_decoys: int) -> None:
    """Write DIR/images, masks (targets), ignore, hazard_masks, pairs/{thermal,rgb}, split/{train,test}.txt,
    samples.csv, objects.csv, README.md (the target definition). Audit: python -m levee_inspect.synth.audit DIR."""
    from tqdm import tqdm

    from levee_inspect.synth.dataset import write_dataset

    with tqdm(total=n + winter_decoys, unit="frame", desc="synth-dataset") as bar:
        res = write_dataset(out_dir, n, seed=seed, pairs=not no_pairs, progress=bar.update, sim_version=sim_version,
                            winter_decoys=winter_decoys)
    click.echo(f"wrote {res['n']} samples ({res['test']} test) to {out_dir} in {res['seconds']:.1f} s "
               f"({res['n'] / max(res['seconds'], 1e-9):.2f} frames/s)")
