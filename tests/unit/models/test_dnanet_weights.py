import os
import pickle

import pytest
import torch

from levee_inspect.errors import InputError
from levee_inspect.models.dnanet import NORMALISATION, DNANet
from levee_inspect.models.weights_io import load_checkpoint, save_checkpoint

ARCH = {"in_channels": 1, "num_classes": 1, "nb_filter": [2, 4, 4], "num_blocks": [1, 1], "deep_supervision": True}


def _ckpt():
    return {"state_dict": DNANet(**ARCH).state_dict(), "arch": ARCH, "train_config": {"epochs": 1},
            "metrics": {"iou": 0.5}, "normalisation": dict(NORMALISATION)}


def test_roundtrip(tmp_path):
    p = save_checkpoint(tmp_path / "w.pt", _ckpt())
    ck = load_checkpoint(p)
    assert ck["arch"] == ARCH and ck["metrics"] == {"iou": 0.5}
    net = DNANet(**ck["arch"])
    net.load_state_dict(ck["state_dict"])
    assert not list(tmp_path.glob("*.tmp"))


class _Evil:
    def __reduce__(self):
        return (os.system, ("touch PWNED_BY_CHECKPOINT",))


def test_malicious_pickle_is_refused(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    bad = tmp_path / "evil.pt"
    ck = _ckpt()
    ck["metrics"] = _Evil()
    torch.save(ck, bad)
    with pytest.raises(InputError) as ei:
        load_checkpoint(bad)
    msg = str(ei.value)
    assert "evil.pt" in msg and "weights_only" in msg
    assert not (tmp_path / "PWNED_BY_CHECKPOINT").exists()
    # a raw (non-torch-zip) pickle stream carrying code is refused too
    raw = tmp_path / "raw.pt"
    raw.write_bytes(pickle.dumps(_Evil()))
    with pytest.raises(InputError):
        load_checkpoint(raw)
    assert not (tmp_path / "PWNED_BY_CHECKPOINT").exists()


def test_missing_keys_garbage_and_absent(tmp_path):
    p = tmp_path / "partial.pt"
    torch.save({"state_dict": {}}, p)
    with pytest.raises(InputError, match="lacks keys"):
        load_checkpoint(p)
    g = tmp_path / "garbage.pt"
    g.write_bytes(b"not a checkpoint at all")
    with pytest.raises(InputError, match="garbage.pt"):
        load_checkpoint(g)
    with pytest.raises(InputError, match="not found"):
        load_checkpoint(tmp_path / "nope.pt")
    with pytest.raises(ValueError):
        save_checkpoint(tmp_path / "x.pt", {"state_dict": {}})
