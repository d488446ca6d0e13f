"""Where numba caches the compiled kernels: a folder keyed by the kernels' own source.

numba's on-disk cache checks only the source file of the function it compiled. A kernel that
inlines or calls a jitted function from another file (forces.py and mesh.py take the contact law
from laws.py), or reads a module-level constant from one (the pair-table columns of
dem/contact.py), keeps its old machine code when that other file changes: numba's "Notes on
Caching" list this. A stale cache would then run the old law or read the wrong pair-table column,
and nothing would say so. So every kernel module is decorated while numba's cache folder is one
named by a hash of all the files the kernels are built from: any edit to any of them compiles
everything afresh, in a new folder.

The folder is under $NUMBA_CACHE_DIR when that is set, else under $XDG_CACHE_HOME/reposelab
(~/.cache/reposelab); the most recently used few are kept and older ones removed.
"""
from __future__ import annotations

import hashlib
import os
import shutil
import time
from contextlib import contextmanager
from pathlib import Path

import numba

PACKAGE = Path(__file__).resolve().parents[1]  # dem/
# Every file whose text a kernel's machine code depends on: the kernel modules and the module
# whose constants they read (tests/test_dem_compile_cache.py checks that this covers their imports).
KERNEL_SOURCES = ("contact.py", "kernels/energy.py", "kernels/forces.py", "kernels/laws.py", "kernels/mesh.py",
                  "kernels/neighbors.py", "kernels/rigid.py", "kernels/compile_cache.py")
PREFIX = "kernels-"
KEEP = 8  # cache folders kept (worktrees and branches side by side each have their own)


def source_key(files=None) -> str:
    """A short hash of the kernels' source files (names and bytes) and numba's version."""
    digest = hashlib.sha256(numba.__version__.encode())
    for name in files if files is not None else KERNEL_SOURCES:
        path = Path(name) if Path(name).is_absolute() else PACKAGE / name
        digest.update(str(name).encode() + b"\0" + path.read_bytes() + b"\0")
    return digest.hexdigest()[:16]


def cache_root() -> Path:
    """The folder the keyed cache folders go in."""
    if os.environ.get("NUMBA_CACHE_DIR"):
        return Path(os.environ["NUMBA_CACHE_DIR"]) / "reposelab"
    base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    return Path(base) / "reposelab" / "numba"


def _prune(root: Path, keep: Path) -> None:
    """Remove all but the KEEP most recently used cache folders (never `keep`)."""
    folders = sorted((p for p in root.glob(PREFIX + "*") if p.is_dir() and p != keep),
                     key=lambda p: p.stat().st_mtime, reverse=True)
    for old in folders[KEEP - 1:]:
        shutil.rmtree(old, ignore_errors=True)  # another process may be removing it too


@contextmanager
def keyed_cache():
    """Decorate kernels inside this block to cache them in the folder of the current source key.

    numba fixes a function's cache location when it is decorated, so the setting is restored on
    leaving. Where the folder cannot be written, numba falls back to its usual places."""
    folder = cache_root() / (PREFIX + source_key())
    try:
        folder.mkdir(parents=True, exist_ok=True)
        now = time.time()
        os.utime(folder, (now, now))  # marks it used, for the pruning
        _prune(folder.parent, folder)
    except OSError:
        pass
    before = numba.config.CACHE_DIR
    numba.config.CACHE_DIR = str(folder)
    try:
        yield folder
    finally:
        numba.config.CACHE_DIR = before
