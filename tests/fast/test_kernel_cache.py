"""The compile cache follows every source of trocar.fast, not only each kernel's own file."""

from __future__ import annotations

import os
import subprocess
import sys
import textwrap

from trocar.fast import kernel_cache

INNER = "from numba import njit\n\n@njit(inline='always')\ndef g():\n    return {value}\n"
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
        refresh(Path({root!r}) / "pkg", Path({root!r}) / "pkg" / "__pycache__" / "stamp")
    from pkg.outer import f
    print(f())
    """
)


def _package(tmp_path, value):
    pkg = tmp_path / "pkg"
    pkg.mkdir(exist_ok=True)
    (pkg / "__init__.py").write_text("")
    (pkg / "inner.py").write_text(INNER.format(value=value))
    (pkg / "outer.py").write_text(OUTER)
    return pkg


def _run(tmp_path, refresh):
    env = {k: v for k, v in os.environ.items() if k != "NUMBA_CACHE_DIR"}
    code = RUN.format(root=str(tmp_path), refresh=refresh)
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env)
    assert out.returncode == 0, out.stderr
    return int(out.stdout.split()[-1])


def test_a_kernel_is_compiled_again_when_only_a_function_it_inlines_changed(tmp_path):
    """numba alone keeps the old machine code of ``f`` when only the file of the function it
    inlines changes; with ``refresh`` first, ``f`` compiles again."""
    _package(tmp_path, 1)
    assert _run(tmp_path, refresh=False) == 1  # compiled and cached
    _package(tmp_path, 2)
    assert _run(tmp_path, refresh=False) == 1  # numba's per-file rule: the stale code
    assert _run(tmp_path, refresh=True) == 2  # every source hashed: compiled again
    assert _run(tmp_path, refresh=True) == 2


def test_refresh_forgets_the_cached_kernels_only_when_a_source_changed(tmp_path):
    pkg = _package(tmp_path, 1)
    stamp = pkg / "__pycache__" / "stamp"
    folder = kernel_cache.cache_folder(pkg / "outer.py")
    cached = [folder / "outer.f-4.py311.nbi", folder / "outer.f-4.py311.1.nbc"]
    other = folder / "unrelated.txt"

    def cache():
        folder.mkdir(parents=True, exist_ok=True)
        for path in (*cached, other):
            path.write_text("x")

    cache()
    assert kernel_cache.refresh(pkg, stamp)  # no stamp yet: forgotten
    assert not any(p.exists() for p in cached) and other.exists()
    assert stamp.read_text().strip() == kernel_cache.digest(kernel_cache.sources(pkg), pkg)
    cache()
    assert not kernel_cache.refresh(pkg, stamp)  # the same sources: kept
    assert all(p.exists() for p in cached)
    (pkg / "inner.py").write_text(INNER.format(value=3))
    assert kernel_cache.refresh(pkg, stamp)
    assert not any(p.exists() for p in cached)


def test_refresh_never_raises_where_it_cannot_write(tmp_path):
    pkg = _package(tmp_path, 1)
    blocker = tmp_path / "file"
    blocker.write_text("")
    assert not kernel_cache.refresh(pkg, blocker / "stamp")  # its folder is a file
