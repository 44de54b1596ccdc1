"""Keep numba's cached machine code of ``trocar.fast`` in step with all of its sources.

numba keys each kernel's cache (``cache=True``) on the kernel's own file. A kernel that inlines
functions of another file (every law kernel inlines ``linalg``, ``dynamics``, ``layout``, …; the
compiled loop inlines the lot) keeps its old machine code when only that other file changes —
after an edit, a ``git pull`` or a checkout of another commit, a law could run the old linear
algebra beside a loop that runs the new, on a different workspace layout
(``tests/fast/test_kernel_cache.py`` shows numba doing it).

``refresh()`` runs before any kernel module is imported (``trocar.fast.kernels`` calls it first):
it hashes every source file of ``trocar.fast`` and, in each folder where numba keeps those files'
cached kernels (next to the sources, under ``NUMBA_CACHE_DIR`` or in the user's cache folder, as
numba's own cache locators choose), compares the digest with the one it kept there
(``kernel-sources.sha256``). Where they differ it deletes that folder's cached kernels of those
files and then records the new digest, so that each kernel compiles again on first use, once: any
edit under ``trocar/fast`` costs one full compilation (about a minute). A folder it cannot write
keeps its kernels (and its old digest: it is tried again next time), and ``refresh`` never
raises. It covers the kernels whose files are in ``trocar/fast``: a kernel of your own elsewhere
that inlines ``trocar.fast`` functions keeps numba's per-file rule (delete its cache after an
update).

Left as is: a process that imported the kernels before another one refreshed, and compiles one of
them lazily afterwards, caches the old code under a fresh digest; start processes after an edit,
not during one.
"""

from __future__ import annotations

import hashlib
import os
import types
import warnings
from pathlib import Path

PACKAGE = Path(os.path.abspath(__file__)).parent
"""The ``trocar.fast`` package folder, as imported (numba names its cache folders after the path
it imported a file from, symbolic links not followed)."""
STAMP_NAME = "kernel-sources.sha256"
"""The file, in each cache folder, that holds the digest of the sources its kernels came from."""


def sources(package: Path = PACKAGE) -> list[Path]:
    """Every Python source of the package, sorted (the generated models are cached apart,
    under their own digest: ``trocar.symbolic.cache``); editors' lock and backup files left out."""
    return sorted(
        p
        for p in package.rglob("*.py")
        if "__pycache__" not in p.parts and not p.name.startswith(".") and p.is_file()
    )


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
    """The code object that ``cache_folder`` hands numba, renamed to each source."""


def cache_folder(source: Path) -> Path:
    """Where numba keeps the cached kernels of ``source``: what its cache machinery chooses for a
    function of that file (``numba.core.caching``, ``NUMBA_CACHE_DIR`` and
    ``NUMBA_CACHE_LOCATOR_CLASSES`` included); the file's ``__pycache__`` folder when that
    interface is not there."""
    try:
        from numba.core import caching

        probe = types.FunctionType(_probe.__code__.replace(co_filename=str(source)), {})
        return Path(caching.CompileResultCacheImpl(probe).locator.get_cache_path())
    except Exception as exc:  # noqa: BLE001 - numba's internals moved: its default folder
        warnings.warn(
            f"trocar.fast.kernel_cache: numba's cache folder of {source.name} not found "
            f"({type(exc).__name__}: {exc}); only its __pycache__ is kept in step with the "
            "sources",
            stacklevel=2,
        )
        return source.parent / "__pycache__"


def forget(files: list[Path], folder: Path) -> int:
    """Delete numba's cached kernels (index and data) of the ``files`` in ``folder``; the number
    of files deleted."""
    gone = 0
    for source in files:
        for pattern in (f"{source.stem}.*.nbi", f"{source.stem}.*.nbc"):
            for cached in folder.glob(pattern):
                cached.unlink(missing_ok=True)
                gone += 1
    return gone


def refresh(package: Path = PACKAGE) -> bool:
    """In every cache folder of ``package``'s sources whose digest is not theirs (or has none):
    the old kernels forgotten, then the new digest recorded. True when any folder was refreshed.
    Never raises; a folder it cannot write keeps its kernels."""
    try:
        files = sources(package)
        now = digest(files, package)
        folders: dict[Path, list[Path]] = {}
        for source in files:
            folders.setdefault(cache_folder(source), []).append(source)
    except Exception:  # noqa: BLE001 - a faster start must never stop an import
        return False
    done = False
    for folder, members in folders.items():
        stamp = folder / STAMP_NAME
        try:
            if stamp.read_text().strip() == now:
                continue
        except Exception:  # noqa: BLE001 - none, or unreadable: not this digest
            pass
        tmp = folder / f"{STAMP_NAME}.{os.getpid()}.tmp"
        try:
            folder.mkdir(parents=True, exist_ok=True)
            tmp.write_text(now + "\n")  # first: a folder it cannot write keeps its kernels
            forget(members, folder)
            os.replace(tmp, stamp)  # last: a folder not wholly forgotten is tried again
            done = True
        except Exception:  # noqa: BLE001
            continue
        finally:
            try:
                tmp.unlink(missing_ok=True)
            except OSError:
                pass
    return done
