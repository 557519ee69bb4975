"""numba's on-disk kernel cache, dropped when any kernel source changed.

numba (``cache=True``) keys a function's saved machine code on the file that defines it
alone. A kernel that calls a kernel of another file has the callee compiled into it, so
editing the callee leaves the caller's cached code as it was: the edit silently does not
run until that cache is removed (numba documents this limit of its cache invalidation).

:func:`ensure_fresh`, called at the start of every ``goanav`` command and of the test
session, keeps one digest of every source file of ``services/`` and ``shared/`` that
mentions numba (their contents, not their times); when it differs from the digest the
cache was built with, every cached kernel of those packages (``*.nbi``, ``*.nbc``) is
removed and recompiled on first use (``goanav warm`` does it ahead). A first run (no
digest yet) removes what is there once. Cheap when nothing changed: one ``stat`` per
source file. It never fails a command: any error reading or removing is ignored.
"""
from __future__ import annotations

import hashlib
import os
from pathlib import Path

PACKAGES = ("services", "shared")
"""The packages whose kernels are ours (below the root that holds them)."""
STAMP = "kernel-sources.sha256"
"""The digest file, in the cache folder (NUMBA_CACHE_DIR, else ``services/__pycache__``)."""


def _sources(root: Path) -> list[Path]:
    return sorted(p for pkg in PACKAGES for p in (root / pkg).rglob("*.py"))


def digest(root: Path) -> str:
    """sha256 over the path and contents of every source file that mentions numba."""
    h = hashlib.sha256()
    for p in _sources(root):
        b = p.read_bytes()
        if b"numba" in b:
            h.update(p.relative_to(root).as_posix().encode() + b"\0" + b + b"\0")
    return h.hexdigest()


def _stamp_path(root: Path) -> Path:
    cache = os.environ.get("NUMBA_CACHE_DIR")
    return (Path(cache) if cache else root / PACKAGES[0] / "__pycache__") / STAMP


def _cached(root: Path) -> list[Path]:
    cache = os.environ.get("NUMBA_CACHE_DIR")
    tops = [Path(cache)] if cache else [root / pkg for pkg in PACKAGES]
    return [p for top in tops for pat in ("*.nbi", "*.nbc") for p in top.rglob(pat)]


def ensure_fresh(root: Path | None = None) -> bool:
    """Remove the cached kernels when a kernel source changed since they were built;
    True when it removed them. ``root``: the folder holding ``services/`` and
    ``shared/`` (default: this checkout's)."""
    root = Path(__file__).resolve().parents[1] if root is None else Path(root)
    stamp = _stamp_path(root)
    try:
        if stamp.exists():
            t = stamp.stat().st_mtime_ns
            if all(p.stat().st_mtime_ns <= t for p in _sources(root)):
                return False                                   # nothing edited since
            old = stamp.read_text().strip()
        else:
            old = ""
        new = digest(root)
        removed = False
        if new != old:
            for p in _cached(root):
                p.unlink(missing_ok=True)
            removed = True
        stamp.parent.mkdir(parents=True, exist_ok=True)
        tmp = stamp.with_name(f"{STAMP}.{os.getpid()}")
        tmp.write_text(new + "\n")
        os.replace(tmp, stamp)                                # newer than the sources now
        return removed
    except OSError:
        return False
