"""Fixtures of the reliability suite: one tiny simulated flight per session, copied per test,
and `cli`, which runs the real CLI in this process (helpers live in faultkit.py)."""

from __future__ import annotations

import os
import shutil
import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parent))

from faultkit import SCENE, CliResult  # noqa: E402


@pytest.fixture(scope="session")
def tiny_flight_src(tmp_path_factory) -> Path:
    """The tiny flight, generated once per session with the real simulator."""
    from levee_inspect.synth.scene import load_scene
    from levee_inspect.synth.writer import write_flight

    out = tmp_path_factory.mktemp("tiny") / "flight"
    write_flight(load_scene(SCENE), out, workers=1, log=lambda *a, **k: None)
    return out


@pytest.fixture
def flight(tmp_path, tiny_flight_src) -> Path:
    """A private copy of the tiny flight (tests may damage it)."""
    dst = tmp_path / "flight"
    shutil.copytree(tiny_flight_src, dst)
    return dst


@pytest.fixture
def cli(capsys):
    """Run `levee-inspect ARGS` in this process through cli.main (exit code, stdout, stderr)."""
    from levee_inspect.cli import main

    def run(*args: str | os.PathLike) -> CliResult:
        capsys.readouterr()
        code = 0
        try:
            main([str(a) for a in args])
        except SystemExit as exc:
            code = exc.code if isinstance(exc.code, int) else (0 if exc.code is None else 1)
        cap = capsys.readouterr()
        return CliResult(code, cap.out, cap.err)

    return run


