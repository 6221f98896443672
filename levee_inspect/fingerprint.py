"""Code fingerprints for cache keys: what a stage's result can depend on, besides its config
and its inputs.

A stage's code fingerprint covers every `levee_inspect` module its module imports,
transitively: found statically from the source (imports inside functions count, and so do the
packages' `__init__` modules, which run on import), so nothing is imported to compute it and a
module nobody listed by hand cannot be forgotten. Beside it, the versions of the third-party
distributions that closure imports (torch, opencv, numpy, laspy, ...), because a new release
can change a result. Both are computed once per process; the parsed import statements are
also kept in a content-addressed memo file in the cache (set_import_memo).
"""

from __future__ import annotations

import ast
import hashlib
import importlib.metadata
import json
import os
import sys
import threading
from functools import lru_cache
from pathlib import Path

from levee_inspect.paths import PACKAGE_DIR

PACKAGE = "levee_inspect"
# distributions that cannot change a stage's result (progress bars, CLI, process tools): a new
# release of one of them must not invalidate the cache
NO_RESULT_DISTRIBUTIONS = frozenset({"tqdm", "click", "psutil", "filelock", "dask", "distributed"})


def module_file(name: str) -> Path | None:
    """The source file of project module `name` (a module or a package's __init__), or None
    when `name` is not a project module (an attribute, say, in `from pkg import attr`)."""
    parts = name.split(".")
    if parts[0] != PACKAGE:
        return None
    base = PACKAGE_DIR.joinpath(*parts[1:])
    for cand in (base.with_suffix(".py"), base / "__init__.py"):
        if cand.is_file():
            return cand
    return None


def _resolve_relative(module: str | None, level: int, importer: str, is_package: bool) -> str:
    pkg = importer if is_package else importer.rpartition(".")[0]
    for _ in range(level - 1):
        pkg = pkg.rpartition(".")[0]
    return f"{pkg}.{module}" if module else pkg


# The import statements of a source file, keyed by the sha256 of its bytes (content-addressed, so
# a stale entry cannot exist). Parsing every module's AST is most of what fingerprinting costs on a
# warm rerun; with a memo file (set_import_memo: the engine's cache directory) a process parses only
# the modules that changed. The statements are stored unresolved: which of them name project
# modules is decided against the files on disk at every call.
_IMPORT_MEMO: dict[str, list] = {}
_IMPORT_MEMO_PATH: Path | None = None
_IMPORT_MEMO_DIRTY = False
_IMPORT_MEMO_LOCK = threading.Lock()


def set_import_memo(path: str | Path | None) -> None:
    """Read (and later save_import_memo to) the import-statement memo at `path` (None: memory only)."""
    global _IMPORT_MEMO_PATH
    with _IMPORT_MEMO_LOCK:
        _IMPORT_MEMO_PATH = Path(path) if path is not None else None
        if _IMPORT_MEMO_PATH is not None and _IMPORT_MEMO_PATH.is_file():
            try:
                loaded = json.loads(_IMPORT_MEMO_PATH.read_text())
            except (OSError, ValueError):
                loaded = {}  # a torn or foreign file: rebuilt from the sources
            if isinstance(loaded, dict):
                _IMPORT_MEMO.update({k: v for k, v in loaded.items() if isinstance(v, list)})


def save_import_memo() -> None:
    """Write the memo if this process parsed anything new (atomic replace)."""
    global _IMPORT_MEMO_DIRTY
    with _IMPORT_MEMO_LOCK:
        if _IMPORT_MEMO_PATH is None or not _IMPORT_MEMO_DIRTY:
            return
        tmp = _IMPORT_MEMO_PATH.with_name(f"{_IMPORT_MEMO_PATH.name}.{os.getpid()}.tmp")
        try:
            tmp.write_text(json.dumps(_IMPORT_MEMO, sort_keys=True))
            os.replace(tmp, _IMPORT_MEMO_PATH)
            _IMPORT_MEMO_DIRTY = False
        except OSError:
            tmp.unlink(missing_ok=True)  # a read-only cache: the memo is an optimisation only


def import_statements(source: bytes, filename: str = "<source>") -> list:
    """The import statements of `source`, unresolved: ["import", name] or ["from", level, module,
    [names]] (imports inside functions included)."""
    global _IMPORT_MEMO_DIRTY
    key = hashlib.sha256(source).hexdigest()[:32]
    hit = _IMPORT_MEMO.get(key)
    if hit is not None:
        return hit
    out: list = []
    for node in ast.walk(ast.parse(source, filename=filename)):
        if isinstance(node, ast.Import):
            out.extend(["import", alias.name] for alias in node.names)
        elif isinstance(node, ast.ImportFrom):
            out.append(["from", node.level, node.module or "", [alias.name for alias in node.names]])
    with _IMPORT_MEMO_LOCK:
        _IMPORT_MEMO[key] = out
        _IMPORT_MEMO_DIRTY = True
    return out


@lru_cache(maxsize=None)
def direct_imports(path: Path, name: str) -> tuple[tuple[str, ...], tuple[str, ...]]:
    """(project modules, third-party top-level names) that the source at `path` imports."""
    is_package = path.name == "__init__.py"
    project: set[str] = set()
    external: set[str] = set()

    def add(mod: str) -> None:
        top = mod.split(".")[0]
        if top == PACKAGE:
            if module_file(mod) is not None:
                project.add(mod)
        elif top and top != "__future__" and top not in sys.stdlib_module_names:
            external.add(top)

    for st in import_statements(path.read_bytes(), str(path)):
        if st[0] == "import":
            add(st[1])
            continue
        _kind, level, module, names = st
        base = _resolve_relative(module or None, level, name, is_package) if level else module
        add(base)
        for alias in names:
            sub = f"{base}.{alias}"
            if base.split(".")[0] == PACKAGE and module_file(sub) is not None:
                project.add(sub)  # `from levee_inspect.io import thermal` imports a module
    return tuple(sorted(project)), tuple(sorted(external))


def _parents(mod: str) -> list[str]:
    parts = mod.split(".")
    return [".".join(parts[:i]) for i in range(1, len(parts))]


@lru_cache(maxsize=None)
def module_closure(root: str, root_file: str | None = None) -> tuple[tuple[str, ...], tuple[str, ...]]:
    """(project modules, third-party top-level names) reachable from module `root`.

    root_file: the source of `root` when it is not a project module (a stage defined in a
    test or a plug-in): it is hashed and walked like the rest."""
    seen: set[str] = set()
    external: set[str] = set()
    todo = [root]
    files: dict[str, Path] = {}
    if root_file:
        files[root] = Path(root_file)
    while todo:
        mod = todo.pop()
        if mod in seen:
            continue
        seen.add(mod)
        path = files.get(mod) or module_file(mod)
        if path is None:
            continue
        proj, ext = direct_imports(path, mod)
        external.update(ext)
        for m in (*proj, *_parents(mod)):
            if m not in seen and module_file(m) is not None:
                todo.append(m)
    return tuple(sorted(seen)), tuple(sorted(external))


def module_label(mod: str) -> str:
    """levee_inspect.imaging.mutual_info -> imaging/mutual_info.py (what `status` prints)."""
    path = module_file(mod)
    if path is None:
        return mod
    return path.relative_to(PACKAGE_DIR).as_posix()


@lru_cache(maxsize=None)
def _file_digest(path: Path, mtime_ns: int, size: int) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()[:16]


def code_digests(root: str, root_file: str | None = None) -> dict[str, str]:
    """{module label: sha256[:16] of its source} over the closure of `root`."""
    mods, _ext = module_closure(root, root_file)
    out = {}
    for m in mods:
        p = Path(root_file) if (root_file and m == root) else module_file(m)
        if p is None:
            continue
        st = p.stat()
        label = module_label(m) if module_file(m) is not None else m
        out[label] = _file_digest(p, st.st_mtime_ns, st.st_size)
    return out


@lru_cache(maxsize=1)
def _distributions() -> dict[str, list[str]]:
    return importlib.metadata.packages_distributions()


@lru_cache(maxsize=None)
def _version(dist: str) -> str:
    try:
        return importlib.metadata.version(dist)
    except importlib.metadata.PackageNotFoundError:
        return "not installed"


def distribution_versions(top_level_names) -> dict[str, str]:
    """{distribution: version} of the third-party top-level import names, except those that
    cannot change a result; a name that is not installed is recorded as 'not installed'."""
    out: dict[str, str] = {}
    dists = _distributions()
    for name in top_level_names:
        for dist in dists.get(name, [name]):
            key = dist.lower()
            if key in NO_RESULT_DISTRIBUTIONS:
                continue
            out[key] = _version(dist)
    return dict(sorted(out.items()))


def stage_fingerprint(cls) -> dict:
    """{"code": {module: digest}, "packages": {dist: version}} for a stage class."""
    mod = cls.__module__
    root_file = None
    if module_file(mod) is None:
        src = getattr(sys.modules.get(mod), "__file__", None)
        root_file = str(Path(src).resolve()) if src else None
    mods, ext = module_closure(mod, root_file)
    del mods
    return {"code": code_digests(mod, root_file), "packages": distribution_versions(ext)}
