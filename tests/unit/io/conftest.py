import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

from ingest_helpers import tiny_flight  # noqa: E402,F401  (fixture for the ingest tests)
