"""tools/annotation_coverage.py counts what it says: every parameter but a method's self/cls."""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path

import pytest

TOOL = Path(__file__).resolve().parents[1] / "tools" / "annotation_coverage.py"
_spec = importlib.util.spec_from_file_location("annotation_coverage", TOOL)
assert _spec is not None and _spec.loader is not None
coverage_tool = importlib.util.module_from_spec(_spec)
sys.modules[_spec.name] = coverage_tool  # dataclasses look their module up
_spec.loader.exec_module(coverage_tool)

SOURCE = """
def free(a: int, b, *args: int, c: str = "", **kw) -> None:
    def inner(x): ...

class C:
    def method(self, y: float, z): ...
    @classmethod
    def build(cls, w) -> "C": ...
    @staticmethod
    def plain(self, v: int): ...

lam = lambda t: t
"""


def test_counts_parameters_but_self_and_cls(tmp_path: Path) -> None:
    path = tmp_path / "sample.py"
    path.write_text(SOURCE)
    count = coverage_tool.count_file(path)
    # free: a b args c kw (5), inner: x, method: y z, build: w, plain: self v (static) -> 11
    assert count.params == 11
    assert count.annotated == 5  # a, args, c, y, v
    missing = sorted(m.split(" ", 1)[1] for m in count.missing)
    assert missing == ["build(w)", "free(b)", "free(kw)", "inner(x)", "method(z)", "plain(self)"]
    assert (count.returns, count.returns_annotated) == (5, 2)


def test_min_fails_below_the_threshold(capsys: object) -> None:
    target = str(TOOL.parents[1] / "trocar" / "errors.py")
    assert coverage_tool.main([target, "--min", "90"]) == 0
    assert coverage_tool.main([target, "--min", "100.5"]) == 1
    parts = coverage_tool.coverage([Path(target)], exclude="errors")
    assert parts == {}


def test_min_fails_when_one_part_is_below_it(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    package = tmp_path / "trocar"
    (package / "good").mkdir(parents=True)
    params = ", ".join(f"p{i}: int" for i in range(10))
    (package / "good" / "many.py").write_text(f"def f({params}) -> None: ...\n")
    (package / "bad.py").write_text("def g(x) -> None: ...\n")
    monkeypatch.setattr(coverage_tool, "ROOT", tmp_path)
    monkeypatch.setattr(coverage_tool, "PACKAGE", package)
    parts = coverage_tool.coverage([package])
    assert parts["trocar/good"].fraction == 1.0 and parts["trocar/bad.py"].fraction == 0.0
    assert sum(c.annotated for c in parts.values()) / sum(c.params for c in parts.values()) > 0.9
    assert coverage_tool.main([str(package), "--min", "90"]) == 1  # overall 10/11, bad.py 0 %
    assert coverage_tool.main([str(package / "good"), "--min", "90"]) == 0
