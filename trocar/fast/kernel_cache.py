"""Keep numba's cached machine code of ``trocar.fast`` in step with all of its sources.

numba keys each kernel's cache (``cache=True``) on the contents of the kernel's own file. A kernel
that inlines functions of another file (every law kernel inlines ``linalg``, ``dynamics``,
``layout``, …; the compiled loop inlines the lot) keeps its old machine code when only that other
file changes — after an edit, a ``git pull`` or a checkout of another commit, a law could run the
old linear algebra beside a loop that runs the new, on a different workspace layout
(``tests/fast/test_kernel_cache.py`` shows numba doing it).

``refresh()`` runs before any kernel module is imported (``trocar.fast.kernels`` calls it first):
it hashes every source file of ``trocar.fast`` and compares the digest with the one it kept beside
the package's cache (``trocar/fast/__pycache__/kernel-sources.sha256``). When they differ it
deletes the cached kernels of every one of those files, where numba keeps them (next to the
sources, under ``NUMBA_CACHE_DIR``, or in the user's cache folder: numba's own cache locators say
which), so that each kernel compiles again on first use, once. A folder that cannot be written
is left as it is.
"""

from __future__ import annotations

import hashlib
import os
from pathlib import Path

PACKAGE = Path(__file__).resolve().parent
"""The ``trocar.fast`` package folder."""
STAMP = PACKAGE / "__pycache__" / "kernel-sources.sha256"
"""Where the digest of the sources the cached kernels were compiled from is kept."""


def sources(package: Path = PACKAGE) -> list[Path]:
    """Every Python source of the package, sorted (the generated models are cached apart,
    under their own digest: ``trocar.symbolic.cache``)."""
    return sorted(p for p in package.rglob("*.py") if "__pycache__" not in p.parts)


def digest(files: list[Path], root: Path = PACKAGE) -> str:
    """SHA-256 of the files' paths (relative to ``root``) and contents."""
    h = hashlib.sha256()
    for path in files:
        h.update(path.relative_to(root).as_posix().encode())
        h.update(b"\0")
        h.update(path.read_bytes())
        h.update(b"\0")
    return h.hexdigest()


def _probe() -> None:
    """A function for numba's cache locators to place (they read its first line number)."""


def cache_folder(source: Path) -> Path:
    """Where numba keeps the cached kernels of ``source``: the first of its cache locators that
    takes the file, as numba chooses (``numba.core.caching``; its ``__pycache__`` folder when
    that interface is not there)."""
    try:
        from numba.core.caching import _CacheImpl

        for locator in _CacheImpl._locator_classes:
            found = locator.from_function(_probe, str(source))
            if found is not None:
                return Path(found.get_cache_path())
    except (ImportError, AttributeError, TypeError):
        pass
    return source.parent / "__pycache__"


def forget(files: list[Path]) -> int:
    """Delete numba's cached kernels (index and data) of every file in ``files``; the number of
    files deleted."""
    gone = 0
    for source in files:
        folder = cache_folder(source)
        for pattern in (f"{source.stem}.*.nbi", f"{source.stem}.*.nbc"):
            for cached in folder.glob(pattern):
                cached.unlink(missing_ok=True)
                gone += 1
    return gone


def refresh(package: Path = PACKAGE, stamp: Path = STAMP) -> bool:
    """Forget every cached kernel of ``package`` when one of its sources changed since the
    digest in ``stamp`` (or when there is none); True when it did. Never raises: a folder that
    cannot be written keeps numba's own per-file rule."""
    try:
        files = sources(package)
        now = digest(files, package)
        if stamp.is_file() and stamp.read_text().strip() == now:
            return False
        forget(files)
        stamp.parent.mkdir(exist_ok=True)
        tmp = stamp.with_suffix(f".{os.getpid()}.tmp")
        tmp.write_text(now + "\n")
        os.replace(tmp, stamp)
        return True
    except OSError:
        return False
