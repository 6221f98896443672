"""Content-addressed disk cache with atomic publish.

Layout under the cache dir:
  objects/<stage>/<kk>/<key>/    one entry: the stage's files + MANIFEST.json (written last)
  tmp/                           entries being written (a crash leaves debris here only)
  runs/<run_id>.json             one record per run (keys per stage), for `status` and `cache clean`
  filehash.json                  memo of raw-file hashes by (path, size, mtime_ns)
  imports.json                   memo of each source file's import statements by its sha256
                                 (levee_inspect.fingerprint; content-addressed, never stale)

An entry exists if and only if its MANIFEST.json exists. Publishing renames a complete temp
dir onto the final path; when two runs race for the same key the loser's rename fails (the
target exists and is not empty) and it discards its copy: both copies are equivalent, so no
lock is needed for entries. Per-frame entries live under objects/ too, each with its own key.
"""

from __future__ import annotations

import errno
import hashlib
import json
import os
import shutil
import threading
import time
import uuid
from pathlib import Path
from typing import Any

from filelock import FileLock

from levee_inspect.config import canonical_json

MANIFEST = "MANIFEST.json"


def sha256_file(path: str | Path, bufsize: int = 1 << 20) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as fh:
        while True:
            b = fh.read(bufsize)
            if not b:
                break
            h.update(b)
    return h.hexdigest()


def digest_files(files: dict[str, str]) -> str:
    """Digest of an entry's content: its relative paths and their sha256 (not its key)."""
    return hashlib.sha256(canonical_json(files).encode()).hexdigest()


def default_cache_dir() -> Path:
    base = os.environ.get("LEVEE_INSPECT_CACHE") or os.path.join(
        os.environ.get("XDG_CACHE_HOME") or os.path.expanduser("~/.cache"), "levee_inspect", "cache"
    )
    return Path(base)


class Cache:
    def __init__(self, root: str | Path):
        self.root = Path(root)
        (self.root / "objects").mkdir(parents=True, exist_ok=True)
        (self.root / "tmp").mkdir(parents=True, exist_ok=True)
        (self.root / "runs").mkdir(parents=True, exist_ok=True)
        self._hash_memo: dict | None = None
        self._memo_lock = threading.Lock()  # a background flight stage hashes files too

    @property
    def import_memo_path(self) -> Path:
        return self.root / "imports.json"

    def sweep_tmp(self) -> int:
        """Remove temp dirs left by runs that died (named <pid>-<uuid>; the pid is gone)."""
        n = 0
        for d in (self.root / "tmp").iterdir():
            pid = d.name.split("-", 1)[0]
            if d.name.startswith("trash-") or not pid.isdigit():
                if d.name.startswith("trash-"):
                    shutil.rmtree(d, ignore_errors=True)
                    n += 1
                continue
            try:
                os.kill(int(pid), 0)
            except ProcessLookupError:
                shutil.rmtree(d, ignore_errors=True)
                n += 1
            except PermissionError:
                continue
        return n

    # --- entries ----------------------------------------------------------------------
    def entry_dir(self, stage: str, key: str) -> Path:
        return self.root / "objects" / stage / key[:2] / key

    def lookup(self, stage: str, key: str) -> dict | None:
        """The manifest of a complete entry, or None. A dir without manifest is debris."""
        d = self.entry_dir(stage, key)
        m = d / MANIFEST
        if not m.is_file():
            if not d.exists():
                return None
            # a published entry appears whole (one rename of a dir holding its manifest): the dir
            # exists, so look again before calling it debris, or a publish that landed between
            # the two checks would be thrown away
            if not m.is_file():
                self._discard(d)
                return None
        try:
            with open(m, encoding="utf-8") as fh:
                return json.load(fh)
        except (OSError, json.JSONDecodeError):
            self._discard(d)
            return None

    def new_temp(self) -> Path:
        d = self.root / "tmp" / f"{os.getpid()}-{uuid.uuid4().hex}"
        d.mkdir(parents=True)
        return d

    def publish(self, stage: str, key: str, tmp: Path, meta: dict, status: str = "ok", reason: str | None = None) -> dict:
        """Hash the files in tmp, write the manifest last, rename onto the entry path."""
        files: dict[str, str] = {}
        for p in sorted(tmp.rglob("*")):
            if p.is_file() and p.name != MANIFEST:
                files[p.relative_to(tmp).as_posix()] = sha256_file(p)
        digest = digest_files(files) if status == "ok" else hashlib.sha256(f"skip:{reason}".encode()).hexdigest()
        manifest = {
            "key": key,
            "stage": stage,
            "status": status,
            "reason": reason,
            "files": files,
            "digest": digest,
            "meta": meta,
            "created": time.time(),
        }
        with open(tmp / (MANIFEST + ".part"), "w", encoding="utf-8") as fh:
            json.dump(manifest, fh, sort_keys=True, default=str)
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp / (MANIFEST + ".part"), tmp / MANIFEST)
        final = self.entry_dir(stage, key)
        final.parent.mkdir(parents=True, exist_ok=True)
        if final.exists() and not (final / MANIFEST).is_file():
            self._discard(final)
        try:
            os.rename(tmp, final)
        except OSError as exc:
            if exc.errno in (errno.ENOTEMPTY, errno.EEXIST) and (final / MANIFEST).is_file():
                # another run published the same key first: keep theirs
                shutil.rmtree(tmp, ignore_errors=True)
                return self.lookup(stage, key) or manifest
            raise
        return manifest

    def force_remove(self, stage: str, key: str) -> None:
        d = self.entry_dir(stage, key)
        if d.exists():
            self._discard(d)

    def _discard(self, d: Path) -> None:
        trash = self.root / "tmp" / f"trash-{uuid.uuid4().hex}"
        try:
            os.rename(d, trash)
        except OSError:
            return
        shutil.rmtree(trash, ignore_errors=True)

    # --- raw input hashing ---------------------------------------------------------------
    def hash_raw(self, path: Path) -> str:
        """sha256 of a raw input file, memoized by (resolved path, size, mtime_ns)."""
        st = path.stat()
        mkey = f"{path.resolve()}|{st.st_size}|{st.st_mtime_ns}"
        memo = self._load_memo()
        if mkey in memo:
            return memo[mkey]
        h = sha256_file(path)
        memo[mkey] = h
        self._dirty = True
        return h

    def _load_memo(self) -> dict:
        with self._memo_lock:
            return self._load_memo_locked()

    def _load_memo_locked(self) -> dict:
        if self._hash_memo is None:
            self._dirty = False
            try:
                with open(self.root / "filehash.json", encoding="utf-8") as fh:
                    self._hash_memo = json.load(fh)
            except (OSError, json.JSONDecodeError):
                self._hash_memo = {}
        return self._hash_memo

    def save_memo(self) -> None:
        if self._hash_memo is None or not getattr(self, "_dirty", False):
            return
        with FileLock(str(self.root / "filehash.json.lock")):
            try:
                with open(self.root / "filehash.json", encoding="utf-8") as fh:
                    on_disk = json.load(fh)
            except (OSError, json.JSONDecodeError):
                on_disk = {}
            on_disk.update(self._hash_memo)
            # unique per writer: fcntl locks do not exclude threads of one process
            tmp = self.root / f"filehash.json.{os.getpid()}.{uuid.uuid4().hex}.tmp"
            with open(tmp, "w", encoding="utf-8") as fh:
                json.dump(on_disk, fh)
            os.replace(tmp, self.root / "filehash.json")
        self._dirty = False

    # --- run records ---------------------------------------------------------------------
    def record_run(self, record: dict) -> Path:
        p = self.root / "runs" / f"{record['run_id']}.json"
        tmp = p.with_suffix(f".{uuid.uuid4().hex}.tmp")
        with open(tmp, "w", encoding="utf-8") as fh:
            json.dump(record, fh, sort_keys=True, default=str)
        os.replace(tmp, p)
        return p

    def runs(self) -> list[dict]:
        out = []
        for p in (self.root / "runs").glob("*.json"):
            try:
                with open(p, encoding="utf-8") as fh:
                    out.append(json.load(fh))
            except (OSError, json.JSONDecodeError):
                continue
        out.sort(key=lambda r: r.get("started", 0))
        return out

    def last_run(self, flight: str | None, pipeline: str) -> dict | None:
        """The newest run record of this pipeline on this flight folder (flight None: on any)."""
        for r in reversed(self.runs()):
            if (flight is None or r.get("flight") == flight) and r.get("pipeline") == pipeline:
                return r
        return None

    # --- listing and cleaning -----------------------------------------------------------
    def entries(self) -> list[dict[str, Any]]:
        out = []
        for m in (self.root / "objects").glob(f"*/*/*/{MANIFEST}"):
            d = m.parent
            size = sum(p.stat().st_size for p in d.rglob("*") if p.is_file())
            out.append({"stage": d.parents[1].name, "key": d.name, "bytes": size, "mtime": m.stat().st_mtime})
        return out

    def clean(self, keep_runs: int | None = None) -> dict:
        """Remove temp debris; with keep_runs, keep only entries used by the last N runs
        (all entries when keep_runs is None are removed)."""
        removed = 0
        freed = 0
        shutil.rmtree(self.root / "tmp", ignore_errors=True)
        (self.root / "tmp").mkdir(parents=True, exist_ok=True)
        keep: set[str] = set()
        runs = self.runs()
        if keep_runs is not None:
            for r in runs[-keep_runs:] if keep_runs > 0 else []:
                keep.update(r.get("keys_used", []))
        for e in self.entries():
            if e["key"] in keep:
                continue
            d = self.entry_dir(e["stage"], e["key"])
            freed += e["bytes"]
            removed += 1
            self._discard(d)
        if keep_runs is not None:
            for r in runs[: max(0, len(runs) - keep_runs)]:
                (self.root / "runs" / f"{r['run_id']}.json").unlink(missing_ok=True)
        else:
            for r in runs:
                (self.root / "runs" / f"{r['run_id']}.json").unlink(missing_ok=True)
        return {"removed": removed, "freed_bytes": freed, "kept": len(keep)}
