"""Fraction of annotated function parameters in trocar/, per part and overall.

A parameter is every positional, keyword-only, ``*args`` and ``**kwargs`` parameter of a ``def``
or ``async def`` (lambdas excluded), except the first parameter of a method when it is named
``self``, ``cls``, ``mcs`` or ``metacls``. Return annotations are counted apart (``__init__`` and
other functions alike).

    python tools/annotation_coverage.py                 # every part of trocar/
    python tools/annotation_coverage.py trocar/control  # only these files or folders
    python tools/annotation_coverage.py --min 90         # exit 1 below 90 % overall or in a part
    python tools/annotation_coverage.py --exclude 'trocar/fast/'  # leave out matching files
    python tools/annotation_coverage.py --missing        # also list the unannotated parameters
"""

from __future__ import annotations

import argparse
import ast
import re
import sys
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PACKAGE = ROOT / "trocar"
_IMPLICIT_FIRST = {"self", "cls", "mcs", "metacls"}


@dataclass
class Count:
    """Annotated / total parameters and returns of one part, with the unannotated ones."""

    params: int = 0
    annotated: int = 0
    returns: int = 0
    returns_annotated: int = 0
    missing: list[str] = field(default_factory=list)

    def add(self, other: Count) -> None:
        self.params += other.params
        self.annotated += other.annotated
        self.returns += other.returns
        self.returns_annotated += other.returns_annotated
        self.missing += other.missing

    @property
    def fraction(self) -> float:
        """Annotated parameters / parameters [-] (1 when there is none)."""
        return self.annotated / self.params if self.params else 1.0

    @property
    def return_fraction(self) -> float:
        return self.returns_annotated / self.returns if self.returns else 1.0


def _functions(
    tree: ast.AST,
) -> Iterator[tuple[ast.FunctionDef | ast.AsyncFunctionDef, bool]]:
    """Every function of ``tree`` with whether it is defined directly in a class body."""
    stack: list[tuple[ast.AST, bool]] = [(tree, False)]
    while stack:
        node, _ = stack.pop()
        for child in ast.iter_child_nodes(node):
            if isinstance(child, ast.FunctionDef | ast.AsyncFunctionDef):
                yield child, isinstance(node, ast.ClassDef)
            stack.append((child, False))


def count_file(path: Path) -> Count:
    """The annotation count of one Python file."""
    tree = ast.parse(path.read_text(encoding="utf-8"), str(path))
    count = Count()
    rel = path.relative_to(ROOT) if path.is_relative_to(ROOT) else path
    for fn, is_method in _functions(tree):
        a = fn.args
        params = [*a.posonlyargs, *a.args]
        is_static = any(
            isinstance(d, ast.Name) and d.id == "staticmethod" for d in fn.decorator_list
        )
        if is_method and not is_static and params and params[0].arg in _IMPLICIT_FIRST:
            params = params[1:]
        params += a.kwonlyargs
        params += [p for p in (a.vararg, a.kwarg) if p is not None]
        for p in params:
            count.params += 1
            if p.annotation is not None:
                count.annotated += 1
            else:
                count.missing.append(f"{rel}:{fn.lineno} {fn.name}({p.arg})")
        count.returns += 1
        count.returns_annotated += fn.returns is not None
    return count


def part_of(path: Path) -> str:
    """``trocar/control`` for a file of a subpackage, ``trocar/bench.py`` for a top module."""
    rel = path.relative_to(PACKAGE)
    return f"trocar/{rel.parts[0]}" if len(rel.parts) > 1 else f"trocar/{rel}"


def coverage(targets: list[Path], exclude: str | None = None) -> dict[str, Count]:
    """The count per part of trocar/ over the Python files under ``targets``, less those whose
    path relative to the repository matches the regular expression ``exclude``."""
    files: set[Path] = set()
    for target in targets:
        target = target.resolve()
        files.update(target.rglob("*.py") if target.is_dir() else [target])
    if exclude:
        pattern = re.compile(exclude)
        files = {f for f in files if not pattern.search(f.relative_to(ROOT).as_posix())}
    parts: dict[str, Count] = {}
    for path in sorted(files):
        parts.setdefault(part_of(path), Count()).add(count_file(path))
    return parts


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("paths", nargs="*", type=Path, default=[PACKAGE])
    parser.add_argument(
        "--min", type=float, default=None, help="fail below this overall or in any part [%%]"
    )
    parser.add_argument("--missing", action="store_true", help="list unannotated parameters")
    parser.add_argument("--exclude", default=None, help="leave out files matching this regex")
    args = parser.parse_args(argv)
    for p in args.paths:
        if not p.resolve().is_relative_to(PACKAGE):
            parser.error(f"{p}: not inside {PACKAGE}")
    parts = coverage(args.paths, args.exclude)
    total = Count()
    print(f"{'part':<34} {'params':>7} {'annotated':>10} {'%':>6} {'returns %':>10}")
    for name, c in parts.items():
        total.add(c)
        print(
            f"{name:<34} {c.params:>7} {c.annotated:>10} {100 * c.fraction:>6.1f} "
            f"{100 * c.return_fraction:>10.1f}"
        )
    print(
        f"{'overall':<34} {total.params:>7} {total.annotated:>10} {100 * total.fraction:>6.1f} "
        f"{100 * total.return_fraction:>10.1f}"
    )
    if args.missing:
        print("\n".join(total.missing))
    if args.min is None:
        return 0
    low = [(n, c) for n, c in [*parts.items(), ("overall", total)] if 100 * c.fraction < args.min]
    for name, c in low:
        print(
            f"{name}: annotated parameters {100 * c.fraction:.1f} % < {args.min} %", file=sys.stderr
        )
    return 1 if low else 0


if __name__ == "__main__":
    sys.exit(main())
