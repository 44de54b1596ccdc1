"""The compile cache follows every source of trocar.fast, not only each kernel's own file."""

from __future__ import annotations

import os
import subprocess
import sys
import textwrap

import pytest

from trocar.fast import kernel_cache

INNER = "from numba import njit\n\n@njit(inline='always')\ndef g():\n    return {value}\n"
"""The inlined function; each test's values differ in length too (Python's bytecode cache trusts a
source of the same size and second)."""
OUTER = textwrap.dedent(
    """
    from numba import njit
    from pkg.inner import g

    @njit(cache=True)
    def f():
        return g()
    """
)
RUN = textwrap.dedent(
    """
    import sys
    from pathlib import Path
    sys.path.insert(0, {root!r})
    if {refresh}:
        from trocar.fast.kernel_cache import refresh
        refresh(Path({root!r}) / "pkg")
    from pkg.outer import f
    print(f())
    """
)


def _package(tmp_path, value):
    """``pkg.outer.f`` returns ``pkg.inner.g()``, inlined; only ``inner.py`` is rewritten."""
    pkg = tmp_path / "pkg"
    pkg.mkdir(exist_ok=True)
    (pkg / "__init__.py").write_text("")
    (pkg / "inner.py").write_text(INNER.format(value=value))
    if not (pkg / "outer.py").exists():
        (pkg / "outer.py").write_text(OUTER)
    return pkg


def _run(tmp_path, refresh, cache_dir):
    env = {k: v for k, v in os.environ.items() if k != "NUMBA_CACHE_DIR"}
    env["PYTHONDONTWRITEBYTECODE"] = "1"
    if cache_dir is not None:
        env["NUMBA_CACHE_DIR"] = str(cache_dir)
    code = RUN.format(root=str(tmp_path), refresh=refresh)
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env)
    assert out.returncode == 0, out.stderr
    return int(out.stdout.split()[-1])


@pytest.mark.parametrize("where", ["next to the sources", "NUMBA_CACHE_DIR"])
def test_a_kernel_is_compiled_again_when_only_a_function_it_inlines_changed(tmp_path, where):
    """numba alone keeps the old machine code of ``f`` when only the file of the function it
    inlines changes; with ``refresh`` first, ``f`` compiles again, wherever numba caches."""
    cache_dir = None if where == "next to the sources" else tmp_path / "numba-cache"
    _package(tmp_path, 1)
    assert _run(tmp_path, False, cache_dir) == 1  # compiled and cached
    _package(tmp_path, 22)
    assert _run(tmp_path, False, cache_dir) == 1  # numba's per-file rule: the stale code
    assert _run(tmp_path, True, cache_dir) == 22  # every source hashed: compiled again
    assert _run(tmp_path, True, cache_dir) == 22
    if cache_dir is not None:
        assert not list((tmp_path / "pkg").glob("__pycache__/*.nb[ic]"))
        assert list(cache_dir.glob(f"*/{kernel_cache.STAMP_NAME}"))


@pytest.fixture
def in_tree(monkeypatch):
    """numba's cache next to the sources, whatever the environment says."""
    from numba.core import config

    monkeypatch.setattr(config, "CACHE_DIR", "")


def _cached(pkg):
    folder = kernel_cache.cache_folder(pkg / "outer.py")
    assert folder == pkg / "__pycache__"
    folder.mkdir(parents=True, exist_ok=True)
    ours = [folder / "outer.f-4.py311.nbi", folder / "outer.f-4.py311.1.nbc"]
    others = [folder / "outer_x.f-1.py311.nbi", folder / "notes.txt"]  # not outer.py's
    for path in (*ours, *others):
        path.write_text("x")
    return folder, ours, others


def test_refresh_forgets_the_cached_kernels_only_when_a_source_changed(tmp_path, in_tree):
    pkg = _package(tmp_path, 1)
    folder, ours, others = _cached(pkg)
    assert kernel_cache.refresh(pkg)  # no digest there yet: forgotten
    assert not any(p.exists() for p in ours) and all(p.exists() for p in others)
    stamp = folder / kernel_cache.STAMP_NAME
    assert stamp.read_text().strip() == kernel_cache.digest(kernel_cache.sources(pkg), pkg)
    folder, ours, others = _cached(pkg)
    assert not kernel_cache.refresh(pkg)  # the same sources: kept
    assert all(p.exists() for p in ours)
    (pkg / "inner.py").write_text(INNER.format(value=3))
    assert kernel_cache.refresh(pkg)
    assert not any(p.exists() for p in ours) and all(p.exists() for p in others)


def test_a_folder_it_cannot_write_keeps_its_kernels_and_is_tried_again(tmp_path, in_tree):
    pkg = _package(tmp_path, 1)
    folder, ours, _ = _cached(pkg)
    tmp = folder / f"{kernel_cache.STAMP_NAME}.{os.getpid()}.tmp"
    tmp.mkdir()  # where the new digest would be written first
    assert not kernel_cache.refresh(pkg)
    assert all(p.exists() for p in ours)  # nothing forgotten
    tmp.rmdir()
    (folder / kernel_cache.STAMP_NAME).mkdir()  # the digest can be written but not put in place
    assert not kernel_cache.refresh(pkg)
    assert not any(p.exists() for p in ours) and not tmp.exists()
    folder, ours, _ = _cached(pkg)
    assert not kernel_cache.refresh(pkg)  # no digest recorded: forgotten again
    assert not any(p.exists() for p in ours)


def test_sources_leave_out_editor_files(tmp_path, in_tree):
    pkg = _package(tmp_path, 1)
    (pkg / ".#inner.py").symlink_to(tmp_path / "nowhere")  # an editor's lock file
    assert [p.name for p in kernel_cache.sources(pkg)] == ["__init__.py", "inner.py", "outer.py"]
    assert kernel_cache.refresh(pkg)
