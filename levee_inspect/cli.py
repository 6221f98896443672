"""The `levee-inspect` console script.

Each sub-command lives in its own module, levee_inspect/commands/<module>.py, which exposes a
click command named `command`. Modules are imported only when their command runs, so
`levee-inspect --help` stays fast (no torch, no open3d at import time).
"""

from __future__ import annotations

import importlib
import importlib.util
import sys

import click

from levee_inspect.errors import LeveeError

# command name -> (module under levee_inspect.commands, one-line help shown by --help)
COMMANDS: dict[str, tuple[str, str]] = {
    "run": ("run", "Run a pipeline over one flight folder."),
    "run-batch": ("run_batch", "Run a pipeline over several flights (serial, process or dask)."),
    "status": ("status", "Show per stage whether a run would hit the cache, and why not."),
    "config": ("config_cmd", "Print the resolved config."),
    "dag": ("dag", "Print a pipeline's stages and wiring."),
    "cache": ("cache_cmd", "List or clean the disk cache."),
    "info": ("info", "Describe thermal, RGB, LiDAR files or a flight folder."),
    "synth": ("synth", "Write a simulated flight folder with ground truth."),
    "synth-dataset": ("synth_dataset", "Write simulated training data (thermal+mask, thermal/RGB pairs)."),
    "match": ("match", "Match one thermal/RGB pair and print the homography."),
    "calibrate": ("calibrate", "Estimate thermal<->RGB extrinsics and delta_t_std into a rig file."),
    "train": ("train", "Train DNA-Net (segmentation) on SIRST or simulated data."),
    "train-superpoint": ("train_superpoint", "Train the cross-modal SuperPoint-style matcher."),
    "evaluate-seg": ("evaluate_seg", "IoU / nIoU / Pd / Fa of a DNA-Net checkpoint on a dataset."),
    "evaluate": ("evaluate", "Hazard-level recall / precision / geolocation error of a run against truth."),
}


class LazyGroup(click.Group):
    """A click group whose commands are imported on first use."""

    def _available(self) -> list[str]:
        out = []
        for name, (mod, _help) in COMMANDS.items():
            if importlib.util.find_spec(f"levee_inspect.commands.{mod}") is not None:
                out.append(name)
        return out

    def list_commands(self, ctx: click.Context) -> list[str]:
        return sorted(self._available())

    def get_command(self, ctx: click.Context, cmd_name: str) -> click.Command | None:
        if cmd_name not in COMMANDS or cmd_name not in self._available():
            return None
        mod = importlib.import_module(f"levee_inspect.commands.{COMMANDS[cmd_name][0]}")
        return mod.command

    def format_commands(self, ctx: click.Context, formatter: click.HelpFormatter) -> None:
        # Help text from the table above, so --help imports no command module.
        rows = [(name, COMMANDS[name][1]) for name in self.list_commands(ctx)]
        if rows:
            with formatter.section("Commands"):
                formatter.write_dl(rows)


@click.group(cls=LazyGroup, context_settings={"help_option_names": ["-h", "--help"]})
@click.option("--debug", is_flag=True, help="Show full tracebacks on errors.")
@click.version_option(package_name="levee_inspect")
@click.pass_context
def cli(ctx: click.Context, debug: bool) -> None:
    """levee-inspect: UAV levee inspection (thermal + RGB + LiDAR) to ranked hazard spots."""
    ctx.ensure_object(dict)
    ctx.obj["debug"] = debug


def main(argv: list[str] | None = None) -> None:
    """Entry point: maps LeveeError to one line + exit code; tracebacks only with --debug."""
    args = list(sys.argv[1:] if argv is None else argv)
    debug = "--debug" in args
    try:
        cli.main(args=args, prog_name="levee-inspect", standalone_mode=False)
    except LeveeError as exc:
        if debug:
            raise
        click.echo(f"error: {exc.one_line()}", err=True)
        sys.exit(exc.exit_code)
    except click.exceptions.Abort:
        click.echo("aborted", err=True)
        sys.exit(130)
    except click.ClickException as exc:
        exc.show()
        sys.exit(2 if isinstance(exc, click.UsageError) else exc.exit_code)
    except KeyboardInterrupt:
        click.echo("interrupted", err=True)
        sys.exit(130)
    except Exception as exc:  # noqa: BLE001 - last resort: one line unless --debug
        if debug:
            raise
        from levee_inspect.errors import describe_unexpected

        click.echo(f"error: {describe_unexpected(exc)}; rerun with --debug for the traceback", err=True)
        sys.exit(1)


if __name__ == "__main__":
    main()
