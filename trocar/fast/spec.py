"""What makes a law fast: one ``LawSpec`` per law, the single place that ties a straightforward
law (``trocar.control.registry``) to its compiled kernel.

A spec names the law and its kernel by id, ``"package.module:function"``. The kernel's module
holds everything else, declared once next to the code that reads it:

- ``function(P, K, q, qd, x_d, xd_d, xdd_d, p_tr, pd_tr, ws, tau) -> D``: the kernel on arrays
  (``numba.njit``), used by ``FastLaw.compute`` and ``compute_into``;
- ``function_at(address, n, nk) -> D``: the same on the law's buffer (a ``numba.cfunc`` of
  signature ``trocar.fast.kernels.buffer.STEP_AT``), used by ``FastLaw.step`` and, by its
  address, by the compiled closed loop;
- ``CONSTANTS``: the ``trocar.fast.constants.ConstantLayout`` of ``K``, which packs the
  straightforward law's options and gives the kernel its offsets.

The straightforward factory is looked up in ``trocar.control.registry`` by the same name, so the
two registries cannot disagree; the fast factory defaults to ``FastLaw`` on the spec.
"""

from __future__ import annotations

import importlib
from collections.abc import Callable
from dataclasses import dataclass
from functools import cache
from typing import TYPE_CHECKING, Any, NamedTuple

from trocar.errors import ConfigurationError
from trocar.fast.constants import ConstantLayout
from trocar.robot.protocol import Robot

if TYPE_CHECKING:
    from trocar.fast.base import FastLaw

__all__ = ["LawKernels", "LawSpec", "load_kernels"]


class LawKernels(NamedTuple):
    """A law's compiled pieces, loaded from its kernel id (``load_kernels``)."""

    step: Any
    """The kernel on arrays (numba dispatcher)."""
    step_at: Any
    """The kernel on the law buffer (numba cfunc, ``STEP_AT``); ``step_at.address`` is its C
    entry point."""
    constants: ConstantLayout
    """The layout of the kernel's constants."""


@dataclass(frozen=True)
class LawSpec:
    """A fast law: ``name`` (as in ``trocar.control.registry``), ``kernel`` (its id,
    ``"package.module:function"``, see the module docstring) and, optionally, ``fast_factory``
    ``(robot, **options) -> FastLaw`` (default: ``FastLaw(robot, law=spec, **options)``)."""

    name: str
    kernel: str
    fast_factory: Callable[..., Any] | None = None

    def __post_init__(self) -> None:
        module, _, function = self.kernel.partition(":")
        if not (
            module and function.isidentifier() and all(map(str.isidentifier, module.split(".")))
        ):
            raise ConfigurationError(
                f"fast law {self.name!r}: kernel id {self.kernel!r} must read "
                "'package.module:function' (e.g. 'trocar.fast.kernels.decoupling:decoupling_step')"
            )

    @property
    def factory(self) -> Callable[..., Any]:
        """The straightforward law's factory ``(robot, **options) -> ControlLaw``."""
        from trocar.control.registry import LAWS, law_names

        try:
            return LAWS[self.name]
        except KeyError:
            raise ConfigurationError(
                f"fast law {self.name!r} has no straightforward law of that name; register it "
                f"first (trocar.control.registry.register_law); laws: {', '.join(law_names())}"
            ) from None

    def kernels(self) -> LawKernels:
        """The compiled pieces (imports the kernel's module: numba, and a compilation the first
        time in a fresh environment)."""
        return load_kernels(self.kernel)

    @property
    def constants(self) -> ConstantLayout:
        """The layout of the kernel's constants (``kernels().constants``)."""
        return self.kernels().constants

    def make(self, robot: Robot, **options: Any) -> FastLaw:
        """The fast law for ``robot`` with ``options`` (those of the straightforward law)."""
        if self.fast_factory is not None:
            return self.fast_factory(robot, **options)
        from trocar.fast.base import FastLaw

        return FastLaw(robot, law=self, **options)


@cache
def load_kernels(kernel: str) -> LawKernels:
    """The kernel ``"package.module:function"``, its ``function_at`` twin and the module's
    ``CONSTANTS``; a ``ConfigurationError`` names what is missing."""
    module_name, _, function = kernel.partition(":")
    try:
        module = importlib.import_module(module_name)
    except ImportError as exc:
        raise ConfigurationError(f"kernel {kernel!r}: cannot import {module_name}: {exc}") from exc
    missing = [n for n in (function, function + "_at", "CONSTANTS") if not hasattr(module, n)]
    if missing:
        raise ConfigurationError(
            f"kernel {kernel!r}: {module_name} defines no {', '.join(missing)} (a law kernel's "
            "module holds the kernel, its '_at' buffer twin and its CONSTANTS layout)"
        )
    step_at = getattr(module, function + "_at")
    if not hasattr(step_at, "address"):
        raise ConfigurationError(
            f"kernel {kernel!r}: {function}_at must be a numba.cfunc of signature "
            "trocar.fast.kernels.buffer.STEP_AT (its address is what the compiled loop calls)"
        )
    constants = module.CONSTANTS
    if not isinstance(constants, ConstantLayout):
        raise ConfigurationError(
            f"kernel {kernel!r}: {module_name}.CONSTANTS must be a ConstantLayout, got "
            f"{type(constants).__name__}"
        )
    return LawKernels(getattr(module, function), step_at, constants)
