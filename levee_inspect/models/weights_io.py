"""Checkpoint files for DNA-Net: safe loading (weights_only) and atomic saving.

Public API
----------
load_checkpoint(path) -> dict
    torch.load(path, map_location="cpu", weights_only=True). A file that fails that check (a pickle
    carrying code or arbitrary objects), is not a torch file, or lacks the required keys is refused with
    InputError naming the file and why. Never falls back to an unsafe load.
save_checkpoint(path, ckpt) -> Path
    Writes atomically (temp file + os.replace) after checking the required keys.
REQUIRED_KEYS = ("state_dict", "arch", "train_config", "metrics", "normalisation")

Checkpoint dict: state_dict (str -> tensor), arch (all DNANet constructor args), train_config (the resolved
training config), metrics (held-out metrics, may be {}), normalisation (see dnanet.NORMALISATION);
resumable run checkpoints add epoch, optimizer, scheduler.
"""

from __future__ import annotations

import os
import pickle
import tempfile
from pathlib import Path

from levee_inspect.errors import InputError

REQUIRED_KEYS = ("state_dict", "arch", "train_config", "metrics", "normalisation")


def load_checkpoint(path: str | os.PathLike) -> dict:
    """Load a checkpoint dict from a local path with weights_only=True (no code execution)."""
    import torch

    p = Path(path)
    if not p.is_file():
        raise InputError("checkpoint file not found", path=p, hint="pass --weights with a .pt written by `levee-inspect train`")
    try:
        ckpt = torch.load(p, map_location="cpu", weights_only=True)
    except pickle.UnpicklingError as exc:
        # weights_only refuses globals/reduce calls: exactly what a malicious or foreign pickle needs.
        reason = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
        raise InputError(
            f"refused to load checkpoint: it fails torch.load(weights_only=True) ({reason[:200]})",
            path=p,
            hint="only checkpoints holding plain tensors/containers are accepted; re-export it with `levee-inspect train`",
        ) from None
    except Exception as exc:  # noqa: BLE001 - truncated zip, not a torch file, ...
        raise InputError(
            f"cannot read checkpoint (not a torch file, or truncated): {type(exc).__name__}: {str(exc).splitlines()[0][:200] if str(exc) else ''}",
            path=p,
        ) from None
    if not isinstance(ckpt, dict):
        raise InputError(f"checkpoint is a {type(ckpt).__name__}, expected a dict", path=p)
    missing = [k for k in REQUIRED_KEYS if k not in ckpt]
    if missing:
        raise InputError(f"checkpoint lacks keys {missing}", path=p, hint=f"a DNA-Net checkpoint has {list(REQUIRED_KEYS)}")
    return ckpt


def save_checkpoint(path: str | os.PathLike, ckpt: dict) -> Path:
    """Atomically write ckpt (must hold REQUIRED_KEYS) to path; returns the path."""
    import torch

    missing = [k for k in REQUIRED_KEYS if k not in ckpt]
    if missing:
        raise ValueError(f"checkpoint lacks keys {missing}")
    p = Path(path)
    p.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=p.name + ".", suffix=".tmp", dir=p.parent)
    os.close(fd)
    try:
        torch.save(ckpt, tmp)
        # mkstemp creates 0600; a checkpoint is a normal shareable file (umask applies).
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(tmp, 0o666 & ~umask)
        os.replace(tmp, p)
    finally:
        if os.path.exists(tmp):
            os.unlink(tmp)
    return p
