"""The common frame of the fast laws: one float64 buffer per law object, three entry points.

A ``FastLaw`` is built from a ``trocar.fast.spec.LawSpec``: the straightforward law of the same
name, built with the same options, validates them (and is what the tests compare against); the
spec's kernel module gives the kernel and the layout that packs those options into the kernel's
constants. Nothing here is specific to one law.

The buffer holds, at fixed offsets (``trocar.fast.kernels.buffer.buffer_layout``): the packed
robot, the law's constants, the packed input state ``[q, q̇, x_d, ẋ_d, ẍ_d, p_tr, ṗ_tr]``, the
output torque and the kernel workspace. Entry points, from the most convenient to the fastest:

- ``compute(q, qd, ref) -> ControlOutput``: the ``ControlLaw`` interface; accepts anything array-
  like and returns new arrays (as the interface requires);
- ``compute_into(q, qd, x_d, xd_d, xdd_d, p_tr, tau_out, pd_tr=None) -> D``: float64
  C-contiguous arrays of the caller, the torque written into ``tau_out``; no NumPy allocation
  (numba's dispatcher makes one small bookkeeping record per array argument, freed at return);
- ``step() -> D``: reads ``self.q``, ``self.qd``, ``self.x_d``, ``self.xd_d``, ``self.xdd_d``,
  ``self.p_tr``, ``self.pd_tr`` (views into the buffer: write into them, e.g.
  ``plant.read_state(law.q, law.qd)``) and writes ``self.tau``; the kernel's buffer twin gets
  only the buffer's address, so nothing at all is allocated.

After any of them, ``self.workspace`` (``trocar.fast.workspace.Workspace``) holds the terms of the
step: tip, D, unsaturated torque, saturation count, A, b + g, J, ...
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np

from trocar.control.law import ControlLaw, ControlOutput, Reference
from trocar.errors import ConfigurationError, NotPositiveDefiniteError, TrocarError
from trocar.fast.chain import ROW, pack_robot
from trocar.robot.protocol import Robot

if TYPE_CHECKING:
    from trocar.fast.spec import LawKernels, LawSpec


class FastLaw(ControlLaw):
    """A fast law: ``FastLaw(robot, law=..., **options)``, ``law`` a registered fast law's name or a
    ``LawSpec``, ``options`` those of the straightforward law. The first construction in a fresh
    environment compiles the kernel (tens of seconds) and caches it on disk; later ones load it.

    Subclasses with a fixed law set ``law_name`` (``FastHierarchicalLaw``, ...)."""

    implementation = "trocar.fast (numba kernel)"
    law_name: str | None = None
    """The law of a subclass that is bound to one (None: given to the constructor)."""

    def __init__(self, robot: Robot, *, law: str | LawSpec | None = None, **options: Any) -> None:
        from trocar.fast.registry import fast_law_spec
        from trocar.fast.spec import LawSpec

        law = self.law_name if law is None else law
        if law is None:
            raise ConfigurationError("FastLaw needs a law: a fast law's name or a LawSpec")
        spec = law if isinstance(law, LawSpec) else fast_law_spec(law)
        self._build(spec.factory(robot, **options), spec.kernels())

    def _build(self, reference: ControlLaw, kernels: LawKernels) -> None:
        """Set up on the straightforward law ``reference`` (options validated) and the spec's
        ``LawKernels``."""
        from trocar.fast import kernels as K
        from trocar.fast.workspace import Workspace

        super().__init__(reference.robot, tau_limit=reference.tau_limit)
        robot = reference.robot
        n = robot.nq
        self.reference = reference
        """The straightforward law with the same options."""
        self.name = reference.name
        constants = kernels.constants.pack(reference, n)
        nk = int(constants.shape[0])
        o_p, o_k, o_s, o_t, o_w, total = K.buffer_layout(n, nk)
        head = K.ENTRY_WORDS
        whole = np.zeros(head + total)
        whole[:head].view(np.int64)[0] = int(kernels.step_at.address)
        buf = whole[head:]
        self._buffer = whole
        self._P = buf[o_p:o_k].reshape(n + 1, ROW)
        self._P[:] = pack_robot(robot).rows
        self._K = buf[o_k:o_s]
        self._K[:] = constants
        self.state = buf[o_s:o_t]
        """Packed input of ``step()``: [q, q̇, x_d, ẋ_d, ẍ_d, p_tr, ṗ_tr] (2 nq + 15,)."""
        s = self.state
        self.q, self.qd = s[:n], s[n : 2 * n]
        self.x_d, self.xd_d = s[2 * n : 2 * n + 3], s[2 * n + 3 : 2 * n + 6]
        self.xdd_d, self.p_tr = s[2 * n + 6 : 2 * n + 9], s[2 * n + 9 : 2 * n + 12]
        self.pd_tr = s[2 * n + 12 :]
        """Trocar velocity [m/s] (zero: fixed trocar); used by the laws with a trocar task."""
        self._zero3 = np.zeros(3)
        self.tau = buf[o_t:o_w]
        """Output of ``step()``: saturated torque (nq,) [N, N·m]."""
        self._X = buf[o_w:].reshape(K.workspace_shape(n))
        self.workspace = Workspace(n, self._X)
        """Named views of the terms of the last step."""
        self._nk = nk
        self._address = buf.ctypes.data
        self._step = kernels.step
        self._step_at = kernels.step_at
        self.step_at_address = int(kernels.step_at.address)
        """C entry point of the kernel's buffer twin (``STEP_AT``), for compiled callers (also
        in the word before the buffer, for ``step()``)."""
        self._run_step_at = K.run_step_at
        self._kernels = K

    # -- ControlLaw interface ------------------------------------------------------------------
    def parameters(self) -> dict:
        out = self.reference.parameters()
        out["implementation"] = self.implementation
        return out

    def reset(self) -> None:
        self.reference.reset()

    def compute(self, q: np.ndarray, qd: np.ndarray, ref: Reference) -> ControlOutput:
        """Joint torque [N, N·m] for measured ``q`` [m, rad], ``qd`` [m/s, rad/s]."""
        f = np.asarray
        tau = self.tau
        D = self._step(
            self._P,
            self._K,
            f(q, np.float64),
            f(qd, np.float64),
            f(ref.x_d, np.float64),
            f(ref.xd_d, np.float64),
            f(ref.xdd_d, np.float64),
            f(ref.p_tr, np.float64),
            self._zero3 if ref.pd_tr is None else f(ref.pd_tr, np.float64),
            self._X,
            tau,
        )
        if not D >= 0.0:
            self._fail(D, q, qd, ref)
        ws = self.workspace
        return ControlOutput(
            tau.copy(), ws.tau_unsaturated.copy(), ws.n_saturated, ws.tip.copy(), D
        )

    # -- fast entry points ---------------------------------------------------------------------
    def compute_into(
        self,
        q: np.ndarray,
        qd: np.ndarray,
        x_d: np.ndarray,
        xd_d: np.ndarray,
        xdd_d: np.ndarray,
        p_tr: np.ndarray,
        tau_out: np.ndarray,
        pd_tr: np.ndarray | None = None,
    ) -> float:
        """Torque into ``tau_out`` (nq,) [N, N·m], saturated; returns D [m].

        All arguments float64, C-contiguous: ``q`` [m, rad], ``qd`` [m/s, rad/s] (nq,); ``x_d``
        [m], ``xd_d`` [m/s], ``xdd_d`` [m/s²], ``p_tr`` [m], ``pd_tr`` [m/s] (3,; None: fixed
        trocar). Errors as ``compute``.
        """
        if pd_tr is None:
            pd_tr = self._zero3
        D = self._step(self._P, self._K, q, qd, x_d, xd_d, xdd_d, p_tr, pd_tr, self._X, tau_out)
        if not D >= 0.0:
            self._fail(D, q, qd, Reference(x_d, xd_d, xdd_d, p_tr, pd_tr))
        return D

    def step(self) -> float:
        """Torque of the state in ``self.state`` into ``self.tau``; returns D [m]. Allocates
        nothing."""
        D = self._run_step_at(self._address, self.nq, self._nk)
        if not D >= 0.0:
            ref = Reference(self.x_d, self.xd_d, self.xdd_d, self.p_tr, self.pd_tr)
            self._fail(D, self.q, self.qd, ref)
        return D

    @property
    def n_saturated(self) -> int:
        """Joints clipped at the last step."""
        return self.workspace.n_saturated

    # -- errors (off the fast path) ------------------------------------------------------------
    def _fail(self, D: float, q: np.ndarray, qd: np.ndarray, ref: Reference) -> None:
        k = self._kernels
        code = -int(D) if D == D else k.NONFINITE
        if code in (k.BAD_SHAPE, k.BAD_INPUT):
            # the straightforward law's own checks name the bad input
            check = getattr(self.reference, "check_inputs", None)
            if check is not None:
                check(q, qd, ref)
            else:
                self.reference.compute(q, qd, ref)
            raise ConfigurationError(
                f"{self.name}: inputs must be finite float64 arrays of shapes q, qd ({self.nq},), "
                f"x_d, xd_d, xdd_d, p_tr (3,) and tau_out ({self.nq},)"
            )
        if code == k.NOT_PD:
            raise NotPositiveDefiniteError.at(
                np.asarray(q), what="the joint-space inertia A(q) (or the task mobility)"
            )
        raise TrocarError(
            f"{self.name}: non-finite torque at q = {np.asarray(q).tolist()}, "
            f"qd = {np.asarray(qd).tolist()} (this is a bug: please report it with this state)"
        )
