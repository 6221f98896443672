import sys
from pathlib import Path

import pytest
import yaml

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "engine"))


@pytest.fixture
def numbers_setup(tmp_path):
    """A numbers flight, a pipeline file naming the test stages, and a config file."""
    import stages_fixture as sf

    flight = tmp_path / "flight"
    flight.mkdir()
    (flight / "numbers.txt").write_text("f0 1\nf1 2\nf2 3\n")
    spec = {"name": "numbers", "stages": {}}
    for sid, st in sf.SPEC["stages"].items():
        spec["stages"][sid] = {"type": sf.REGISTRY[st["type"]], "inputs": st["inputs"]}
    pipe = tmp_path / "numbers.yaml"
    pipe.write_text(yaml.safe_dump(spec))
    cfg = tmp_path / "base.yaml"
    cfg.write_text("square:\n  factor: 1\nreport:\n  title: hello\n")
    return flight, pipe, cfg
