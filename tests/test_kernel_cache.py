"""numba's cached kernels are dropped when a kernel source changes (shared/kernel_cache.py),
in a tree of its own (the checkout's cache is never touched here)."""
from __future__ import annotations

import os

import pytest

from shared.kernel_cache import STAMP, digest, ensure_fresh


@pytest.fixture()
def tree(tmp_path, monkeypatch):
    monkeypatch.delenv("NUMBA_CACHE_DIR", raising=False)
    (tmp_path / "services" / "planner" / "__pycache__").mkdir(parents=True)
    (tmp_path / "shared").mkdir()
    (tmp_path / "services" / "planner" / "kernels.py").write_text("from numba import njit\n")
    (tmp_path / "shared" / "libm.py").write_text("import numba\n")
    (tmp_path / "services" / "planner" / "core.py").write_text("x = 1\n")
    return tmp_path


def cached(root):
    p = root / "services" / "planner" / "__pycache__"
    for name in ("kernels.f-1.py311.nbi", "kernels.f-1.py311.1.nbc"):
        (p / name).write_bytes(b"code")
    return sorted(p.glob("*.nb?"))


def bump(path):
    """Write the file again, its time surely past the stamp's."""
    st = path.stat()
    os.utime(path, ns=(st.st_atime_ns, st.st_mtime_ns + 10**9))


def test_the_first_run_drops_what_is_there_and_leaves_a_digest(tree):
    files = cached(tree)
    assert ensure_fresh(tree) is True
    assert not any(p.exists() for p in files)
    stamp = tree / "services" / "__pycache__" / STAMP
    assert stamp.read_text().strip() == digest(tree)


def test_nothing_changed_keeps_the_cache(tree):
    ensure_fresh(tree)
    files = cached(tree)
    assert ensure_fresh(tree) is False
    assert all(p.exists() for p in files)


def test_an_edited_kernel_of_another_file_drops_every_cached_kernel(tree):
    ensure_fresh(tree)
    files = cached(tree)                   # kernels.py's code, which inlines libm's
    lib = tree / "shared" / "libm.py"
    lib.write_text("import numba\n# hypot changed\n")
    bump(lib)
    assert ensure_fresh(tree) is True
    assert not any(p.exists() for p in files)


def test_a_file_without_kernels_or_a_touch_keeps_the_cache(tree):
    ensure_fresh(tree)
    files = cached(tree)
    core = tree / "services" / "planner" / "core.py"
    core.write_text("x = 2\n")
    bump(core)
    bump(tree / "services" / "planner" / "kernels.py")        # touched, same contents
    assert ensure_fresh(tree) is False
    assert all(p.exists() for p in files)


def test_numba_cache_dir_holds_the_stamp_and_the_kernels(tree, tmp_path_factory, monkeypatch):
    cache = tmp_path_factory.mktemp("numba-cache")
    monkeypatch.setenv("NUMBA_CACHE_DIR", str(cache))
    (cache / "k.nbi").write_bytes(b"code")
    assert ensure_fresh(tree) is True
    assert not (cache / "k.nbi").exists() and (cache / STAMP).exists()
