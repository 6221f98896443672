"""`levee-inspect train`: train DNA-Net on a SIRST-layout or simulator-layout dataset."""

from __future__ import annotations

import json

import click


@click.command(name="train")
@click.option("--data", "data_dir", required=True, type=click.Path(file_okay=False), help="Dataset root (images/, masks/, split files).")
@click.option("--split", default=None, help="Training split file (default: the layout's train/trainval list).")
@click.option("--val-split", "--eval-split", "eval_split", default=None, help="Validation split: best.pt is chosen on it (default: the layout's val list, e.g. idx_427/val.txt, when disjoint from the training split).")
@click.option("--val-data", "val_data", default=None, type=click.Path(file_okay=False), help="Validation frames from another dataset (e.g. other simulator seeds): its val list, else its test list.")
@click.option("--test-split", default=None, help="Test split, evaluated beside validation for the learning curve only, never chosen on (default: the layout's test list).")
@click.option("-c", "--config", "config_path", default=None, type=click.Path(dir_okay=False), help="YAML with keys model, training.")
@click.option("--out", "out_dir", required=True, type=click.Path(file_okay=False), help="Run directory (last.pt, best.pt, log.jsonl).")
@click.option("--resume", is_flag=True, help="Continue from RUN_DIR/last.pt.")
@click.option("--epochs", type=int, default=None, help="Override training.epochs.")
@click.option("--max-minutes", type=float, default=None, help="Override training.max_minutes (stop cleanly after it).")
@click.option("--threads", type=int, default=None, help="Override training.threads.")
@click.option("--until-epoch", type=int, default=None, help="Stop cleanly after this epoch (resumable; e.g. to anneal on a shorter cosine with --resume --epochs N).")
@click.option("--no-progress", is_flag=True, help="No progress bars (logs only).")
def command(data_dir, split, eval_split, val_data, test_split, config_path, out_dir, resume, epochs, max_minutes, threads, until_epoch, no_progress):
    """Train DNA-Net: Soft-IoU, Adagrad, cosine lr; writes RUN_DIR/best.pt (chosen on validation) and last.pt."""
    from levee_inspect.training.train_seg import load_train_config, train

    over: dict = {"training": {}}
    if epochs is not None:
        over["training"]["epochs"] = epochs
    if max_minutes is not None:
        over["training"]["max_minutes"] = max_minutes
    if threads is not None:
        over["training"]["threads"] = threads
    cfg = load_train_config(config_path, over)
    result = train(cfg, data_dir, out_dir, split=split, eval_split=eval_split, test_split=test_split, resume=resume,
                   eval_data_dir=val_data, until_epoch=until_epoch,
                   progress=not no_progress)
    click.echo(json.dumps(result))
