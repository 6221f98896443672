import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parent))


@pytest.fixture
def flight(tmp_path):
    d = tmp_path / "flight"
    d.mkdir()
    (d / "numbers.txt").write_text("f0 1\nf1 2\nf2 3\nf3 4\nf4 5\n")
    return d
