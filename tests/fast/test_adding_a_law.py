"""docs/adding_a_law.md runs as written: its two new files are put where they say (in a temporary
folder added to the package's search path), its two registry entries are added, and the new law
then works everywhere with nothing else touched — the fast twin against the straightforward law,
and in the compiled loop."""

from __future__ import annotations

import re
import sys
from pathlib import Path

import numpy as np
import pytest

import trocar.control
import trocar.control.registry as control_registry
import trocar.fast.kernels
import trocar.fast.registry as fast_registry
from tests.fast.parity import assert_same_torque
from trocar.errors import ConfigurationError
from trocar.fast.spec import load_kernels

DOC = Path(__file__).resolve().parents[2] / "docs" / "adding_a_law.md"
PACKAGES = {"trocar/control": trocar.control, "trocar/fast/kernels": trocar.fast.kernels}
REGISTRIES = {"trocar/control/registry.py": "law", "trocar/fast/registry.py": "fast law"}


def _blocks() -> tuple[dict[str, str], dict[str, str]]:
    """The doc's Python blocks: new files (``# new file: PATH``) and registry additions
    (``# add to: PATH ...``), by path."""
    new, added = {}, {}
    for block in re.findall(r"```python\n(.*?)```", DOC.read_text(), flags=re.S):
        first, _, body = block.partition("\n")
        if m := re.match(r"# new file: (\S+)$", first):
            new[m.group(1)] = body
        elif m := re.match(r"# add to: (\S+)", first):
            added[m.group(1)] = body
    return new, added


def test_the_doc_touches_two_files_per_law():
    new, added = _blocks()
    assert sorted(added) == sorted(REGISTRIES)
    assert len(new) == 2
    law_files = [p for p in new if p.startswith("trocar/control/")]
    kernel_files = [p for p in new if p.startswith("trocar/fast/")]
    # the straightforward law: its file + the control registry; the fast twin: its kernel file +
    # the fast registry
    assert len(law_files) == len(kernel_files) == 1


@pytest.fixture
def doc_law(tmp_path):
    """Install the doc's law as the doc says; undo it afterwards."""
    new, added = _blocks()
    laws, fast_laws = dict(control_registry.LAWS), dict(fast_registry.FAST_LAWS)
    paths, modules = [], []
    try:
        for path, code in new.items():
            folder, name = path.rsplit("/", 1)
            package = PACKAGES[folder]
            where = tmp_path / folder.replace("/", "_")
            where.mkdir(exist_ok=True)
            (where / name).write_text(code)
            package.__path__.append(str(where))
            paths.append((package, str(where)))
            modules.append(f"{package.__name__}.{name.removesuffix('.py')}")
        names = [_add(path, code) for path, code in added.items()]
        assert len(set(names)) == 1, names
        yield names[0]
    finally:
        control_registry.LAWS.clear()
        control_registry.LAWS.update(laws)
        fast_registry.FAST_LAWS.clear()
        fast_registry.FAST_LAWS.update(fast_laws)
        for package, where in paths:
            package.__path__.remove(where)
        for module in modules:
            sys.modules.pop(module, None)
        load_kernels.cache_clear()


def _add(path: str, code: str) -> str:
    """Do what the block says to the registry ``path``: run its imports, register its entry."""
    namespace = dict(vars(control_registry if REGISTRIES[path] == "law" else fast_registry))
    entries = []
    for line in code.splitlines():
        if line.startswith(("from ", "import ")):
            exec(line, namespace)
        elif m := re.match(r'\s+"([^"]+)": (.+),$', line):  # an entry of LAWS
            control_registry.register_law(m.group(1), eval(m.group(2), namespace))
            entries.append(m.group(1))
        elif m := re.match(r"\s+(LawSpec\(.+\)),$", line):  # an entry of FAST_LAWS
            spec = eval(m.group(1), namespace)
            fast_registry.register_fast_law(spec)
            entries.append(spec.name)
    assert len(entries) == 1, f"{path}: one entry expected, got {entries}"
    return entries[0]


def test_the_doc_law_and_its_fast_twin_agree(doc_law, d2m2, chain7):
    assert doc_law in control_registry.law_names() and doc_law in fast_registry.fast_law_names()
    for robot in (d2m2, chain7):
        assert_same_torque(doc_law, robot, {})
        assert_same_torque(doc_law, robot, {"kp": 900.0, "kd": 10.0, "alpha": -500.0})
        assert assert_same_torque(doc_law, robot, {"friction_compensation": True,
                                                   "tau_limit": 2.0}) > 0  # fmt: skip
    with pytest.raises(ConfigurationError, match="alpha must be finite and <= 0"):
        fast_registry.make_fast_law(doc_law, d2m2, alpha=1.0)


def test_the_doc_law_runs_in_the_compiled_loop(doc_law, d2m2):
    from trocar.control.registry import make_law
    from trocar.experiment import build_trocar_motion
    from trocar.fast.loop import simulate_fast
    from trocar.fast.plant import FastChainPlant
    from trocar.scenario import reference_scenario
    from trocar.sim.loop import simulate

    sc = reference_scenario(d2m2)
    path, motion = sc.path("helix"), build_trocar_motion("fixed", sc.p_tr)
    common = dict(q_guess=sc.q_nom, max_steps=100)
    fast_law = fast_registry.make_fast_law(doc_law, d2m2, tau_limit=d2m2.tau_max)
    fast = simulate_fast(fast_law, FastChainPlant(d2m2), path, motion, **common)
    slow = simulate(make_law(doc_law, d2m2, tau_limit=d2m2.tau_max), FastChainPlant(d2m2), path,
                    motion, **common)  # fmt: skip
    assert fast.log.n == slow.log.n == 100
    scale = float(np.max(np.abs(slow.log.tau)))
    assert scale > 0 and float(np.max(np.abs(fast.log.tau - slow.log.tau))) <= 1e-9 * scale
