import subprocess
import sys
from pathlib import Path

import pytest


@pytest.fixture(scope="session")
def tiny_flight(tmp_path_factory):
    """A tiny simulated flight (6 thermal frames), generated once per session."""
    flight = tmp_path_factory.mktemp("tiny") / "flight"
    r = subprocess.run([sys.executable, "-m", "levee_inspect.cli", "synth", str(Path(__file__).with_name("tiny_scene.yaml")),
                        "--out", str(flight)], capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stderr[-2000:]
    return flight
