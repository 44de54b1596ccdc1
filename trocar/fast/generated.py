"""The robot-specific dynamics that the compiled loop uses for its forward dynamics.

A forward dynamics needs A(q) and b(q, q̇) + g(q). The chain kernels (``kernels.dynamics``)
compute them for any packed chain, every term from the parameter rows; the symbolic model of
the robot (``trocar.symbolic``: its ``dynamics_terms``, the parameters folded into the code, the
zero terms gone, each sine and cosine once) computes the same numbers with about half the work on
D2M2 (``benchmarks/bench_variants.py`` measures both in the same run). The observer's prediction,
the zero-order-hold prediction and the Pinocchio-twin plant's RK4 call it by the address of its
C entry point (``dynamics_terms_at``); address 0 means "use the chain kernels".

The model is generated once per robot description and kept on disk (``trocar.symbolic.cache``:
about 2 s for D2M2, then milliseconds). ``TROCAR_GENERATED_DYNAMICS=0`` in the environment turns
it off (every forward dynamics then runs on the chain kernels), for a comparison or when the
cache folder cannot be written.
"""

from __future__ import annotations

import os
import warnings

from trocar.robot.protocol import Robot

ENVIRONMENT = "TROCAR_GENERATED_DYNAMICS"
"""Set it to ``0`` to run every forward dynamics of the compiled loop on the chain kernels."""


def enabled() -> bool:
    """Whether the compiled loop uses generated dynamics (``TROCAR_GENERATED_DYNAMICS`` is not 0)."""
    return os.environ.get(ENVIRONMENT, "1").strip() not in ("0", "no", "false", "off")


def dynamics_terms_address(robot: Robot | None) -> int:
    """The address of ``robot``'s generated ``dynamics_terms_at`` (C: ``void(double* q,
    double* qd, double* out)``, out = [A; b + g] (nq + 1, nq) row-major), generated on first use;
    0 without a robot or when ``enabled()`` is False."""
    if robot is None or not enabled():
        return 0
    from trocar.errors import ConfigurationError
    from trocar.symbolic.cache import cache_folder, compiled_model

    try:
        module, _ = compiled_model(robot)
    except (OSError, ConfigurationError) as exc:  # a cache that cannot be written, a model it lacks
        warnings.warn(
            f"robot {robot.name!r}: no generated dynamics ({exc}); the compiled loop's forward "
            f"dynamics run on the chain kernels (the same numbers to round-off, slower). The "
            f"cache folder is {cache_folder(robot).parent}: make it writable, point "
            f"TROCAR_CACHE at one that is, or set {ENVIRONMENT}=0 to silence this",
            GeneratedDynamicsWarning,
            stacklevel=2,
        )
        return 0
    return int(module.dynamics_terms_at.address)


class GeneratedDynamicsWarning(UserWarning):
    """The robot's generated dynamics could not be made or loaded: the chain kernels run."""


def describe(address: int) -> str:
    """What a forward dynamics at ``address`` runs on, for a log's metadata."""
    return "generated (trocar.symbolic dynamics_terms)" if address else "chain kernels"
