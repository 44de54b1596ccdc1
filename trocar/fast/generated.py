"""The robot-specific dynamics that the compiled loop uses for its forward dynamics.

A forward dynamics needs A(q) and b(q, q̇) + g(q). The chain kernels (``kernels.dynamics``)
compute them for any packed chain, every term from the parameter rows; the symbolic model of
the robot (``trocar.symbolic``: its ``dynamics_terms``, the parameters folded into the code, the
zero terms gone, each sine and cosine once) computes the same numbers in a fraction of the time
(``benchmarks/bench_symbolic.py``: 0.16 of ``chain_dynamics`` on D2M2, 0.36 on the Panda;
``benchmarks/bench_variants.py`` measures the loop both ways in the same run). The observer's
prediction, the zero-order-hold prediction and the Pinocchio-twin plant's RK4 (when it runs the
controller's model, ``FastChainPlant(generated_dynamics=True)``) call it by the address of its C
entry point (``dynamics_terms_at``); address 0 means "use the chain kernels".

The model is generated once per robot description and kept on disk (``trocar.symbolic.cache``;
the generation and compilation are timed by ``benchmarks/bench_symbolic.py``), then loaded.
``TROCAR_GENERATED_DYNAMICS=0`` in the environment turns it off (every forward dynamics then runs
on the chain kernels), for a comparison or when the cache folder cannot be written; when the model
cannot be made, the chain kernels run and a ``GeneratedDynamicsWarning`` says why.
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
    from trocar.symbolic.cache import cache_folder, compiled_model

    try:
        module, _ = compiled_model(robot)
        return int(module.dynamics_terms_at.address)
    except Exception as exc:  # noqa: BLE001 - a faster path missing must never stop a run
        # a cache that cannot be written, a model it lacks, a failed compilation
        warnings.warn(
            f"robot {robot.name!r}: no generated dynamics ({type(exc).__name__}: {exc}); the "
            "compiled loop's forward "
            f"dynamics run on the chain kernels (the same numbers to round-off, slower). The "
            f"cache folder is {cache_folder(robot).parent}: make it writable, point "
            f"TROCAR_CACHE at one that is, or set {ENVIRONMENT}=0 to silence this",
            GeneratedDynamicsWarning,
            stacklevel=2,
        )
        return 0


class GeneratedDynamicsWarning(UserWarning):
    """The robot's generated dynamics could not be made or loaded: the chain kernels run."""


def describe(address: int) -> str:
    """What a forward dynamics at ``address`` runs on, for a log's metadata."""
    return "generated (trocar.symbolic dynamics_terms)" if address else "chain kernels"
