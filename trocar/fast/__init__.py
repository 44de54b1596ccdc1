"""Fast control laws: one compiled kernel per law (numba, cached on disk), same torque as the
straightforward laws of ``trocar.control`` to round-off.

``import trocar.fast`` is cheap: numba is imported when a fast law is first built. The first
build in a fresh environment compiles the kernels (tens of seconds, once); later processes load
them from the on-disk cache.

- ``FastDecouplingLaw(robot, reading="compensated"|"literal", kp=..., kd=..., alpha=...)``: eq. (15)
- ``FastHierarchicalLaw``, ``FastAugmentedLaw``, ``FastDampedPostureLaw``: the laws beyond the paper
- ``make_fast_law(name, robot, **options)``, ``fast_law_names()``: by registry name; a new fast
  law is a ``LawSpec`` (``register_fast_law``), see docs/adding_a_law.md
- ``pack_robot(robot)``: the robot as the kernels read it (``trocar.fast.chain``)
- ``simulate_fast(law, plant, path, trocar, ...)``: the closed loop of ``trocar.sim.simulate`` in
  one compiled call (``trocar.fast.loop``); ``FastChainPlant``: the compiled twin of
  ``PinocchioPlant`` (``trocar.fast.plant``)
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

__all__ = [
    "FastAugmentedLaw",
    "FastChainPlant",
    "FastDampedPostureLaw",
    "FastDecouplingLaw",
    "FastHierarchicalLaw",
    "LawSpec",
    "fast_law_names",
    "make_fast_law",
    "pack_robot",
    "register_fast_law",
    "simulate_fast",
]

_LAZY = {
    "FastDecouplingLaw": "trocar.fast.decoupling",
    "FastHierarchicalLaw": "trocar.fast.trocar_laws",
    "FastAugmentedLaw": "trocar.fast.trocar_laws",
    "FastDampedPostureLaw": "trocar.fast.trocar_laws",
    "fast_law_names": "trocar.fast.registry",
    "make_fast_law": "trocar.fast.registry",
    "register_fast_law": "trocar.fast.registry",
    "LawSpec": "trocar.fast.spec",
    "pack_robot": "trocar.fast.chain",
    "simulate_fast": "trocar.fast.loop",
    "FastChainPlant": "trocar.fast.plant",
}

if TYPE_CHECKING:  # pragma: no cover
    from trocar.fast.chain import pack_robot
    from trocar.fast.decoupling import FastDecouplingLaw
    from trocar.fast.loop import simulate_fast
    from trocar.fast.plant import FastChainPlant
    from trocar.fast.registry import fast_law_names, make_fast_law, register_fast_law
    from trocar.fast.spec import LawSpec
    from trocar.fast.trocar_laws import FastAugmentedLaw, FastDampedPostureLaw, FastHierarchicalLaw


def __getattr__(name: str) -> Any:
    if name in _LAZY:
        import importlib

        return getattr(importlib.import_module(_LAZY[name]), name)
    raise AttributeError(f"module 'trocar.fast' has no attribute {name!r}")
