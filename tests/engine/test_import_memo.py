"""The content-addressed memo of import statements (levee_inspect.fingerprint): the same
closure and digests with and without it, reused across processes, never stale."""

import json
import subprocess
import sys

from levee_inspect import fingerprint as fp


def test_statements_are_unresolved_and_keyed_by_content(tmp_path, monkeypatch):
    monkeypatch.setattr(fp, "_IMPORT_MEMO", {})
    src = b"import os\nfrom . import thermal\nfrom levee_inspect.io import (rgb,\n  lidar)\n\ndef f():\n    import cv2\n"
    st = fp.import_statements(src)
    assert ["import", "os"] in st and ["import", "cv2"] in st
    assert ["from", 1, "", ["thermal"]] in st and ["from", 0, "levee_inspect.io", ["rgb", "lidar"]] in st
    assert len(fp._IMPORT_MEMO) == 1
    # another source, another entry: a changed file can never hit an old entry
    fp.import_statements(src + b"import numpy\n")
    assert len(fp._IMPORT_MEMO) == 2


def test_memo_file_gives_the_same_fingerprints_and_is_reused(tmp_path):
    memo = tmp_path / "imports.json"
    code = ("import json, sys\nfrom levee_inspect import fingerprint as fp\n"
            "fp.set_import_memo(sys.argv[1])\n"
            "from levee_inspect.stages.export import Export\nfrom levee_inspect.stages.segment import Segment\n"
            "out = {c.__name__: fp.stage_fingerprint(c) for c in (Export, Segment)}\n"
            "fp.save_import_memo()\nprint(json.dumps(out, sort_keys=True))\n")
    runs = [subprocess.run([sys.executable, "-c", code, str(memo)], capture_output=True, text=True, check=True)
            for _ in range(2)]
    first = json.loads(runs[0].stdout)
    assert memo.is_file() and len(json.loads(memo.read_text())) > 20
    assert json.loads(runs[1].stdout) == first  # read from the memo: identical fingerprints
    no_memo = subprocess.run([sys.executable, "-c", code.replace("fp.set_import_memo(sys.argv[1])", "pass"), "x"],
                             capture_output=True, text=True, check=True)
    assert json.loads(no_memo.stdout) == first  # parsed from the sources: identical too
    assert "imaging/chips.py" in first["Export"]["code"] and "torch" in first["Segment"]["packages"]


def test_a_torn_memo_file_is_rebuilt(tmp_path, monkeypatch):
    monkeypatch.setattr(fp, "_IMPORT_MEMO", {})
    memo = tmp_path / "imports.json"
    memo.write_text("{not json")
    fp.set_import_memo(memo)
    try:
        st = fp.import_statements(b"import numpy\n")
        assert st == [["import", "numpy"]]
        fp.save_import_memo()
        assert json.loads(memo.read_text())
    finally:
        fp.set_import_memo(None)
