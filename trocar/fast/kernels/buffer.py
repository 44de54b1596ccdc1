"""A fast law's buffer: one float64 array holding, at fixed offsets, the packed robot, the law's
constants, its packed input state ``[q, q̇, x_d, ẋ_d, ẍ_d, p_tr, ṗ_tr]``, the output torque and
the workspace; and the law kernels' entry point over it.

Every law kernel has a twin ``<kernel>_at(address, n, nk) -> D``: a C function (``numba.cfunc``
of signature ``STEP_AT``) that views the buffer at ``address`` and runs the kernel on it. Its
address is all a caller needs: ``FastLaw.step()`` (through ``run_step_at``, which reads it from
the word before the buffer) and the compiled closed loop (``trocar.fast.loop_kernels.run_loop``)
call it through ``call_step_at``, so neither has a list of laws to keep, and nothing is allocated
per call.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

from llvmlite import ir
from numba import carray, njit, types
from numba.core.extending import intrinsic

from trocar.fast import chain as C
from trocar.fast.kernels.layout import LK, rows2

STEP_AT = types.float64(types.int64, types.int64, types.int64)
"""Signature of a law's buffer entry point: ``D = step_at(address, n, nk)`` (D [m] ≥ 0, or
−status on failure)."""


if TYPE_CHECKING:
    # What compiled code calls. The intrinsics themselves (below) are typed by numba: their
    # parameters are numba types and they return (signature, codegen).

    def _f64_pointer(address: int) -> Any:
        """The integer ``address`` as a ``float64*``."""
        ...

    def _i64_pointer(address: int) -> Any:
        """The integer ``address`` as an ``int64*``."""
        ...

    def call_step_at(fn: int, address: int, n: int, nk: int) -> float:
        """D [m] (or −status) of the law entry point at ``fn`` on the buffer at ``address``."""
        ...

else:

    def _pointer_cast(dtype: Any) -> Any:
        """An intrinsic that casts an integer address to a ``dtype*`` (so that ``carray`` can view
        it)."""

        @intrinsic
        def cast(typingctx: Any, address: Any) -> Any:
            sig = types.CPointer(dtype)(address)

            def codegen(context: Any, builder: Any, signature: Any, args: Any) -> Any:
                return builder.inttoptr(args[0], context.get_value_type(types.CPointer(dtype)))

            return sig, codegen

        return cast

    _f64_pointer = _pointer_cast(types.float64)
    _i64_pointer = _pointer_cast(types.int64)

    @intrinsic
    def call_step_at(typingctx: Any, fn: Any, address: Any, n: Any, nk: Any) -> Any:
        """``((double (*)(int64, int64, int64)) fn)(address, n, nk)``: the law entry point whose
        address is ``fn`` (a ``STEP_AT`` cfunc's ``.address``) on the buffer at ``address``."""
        if not all(isinstance(t, types.Integer) for t in (fn, address, n, nk)):
            return None
        sig = types.float64(fn, address, n, nk)

        def codegen(context: Any, builder: Any, signature: Any, args: Any) -> Any:
            i64 = ir.IntType(64)
            fnty = ir.FunctionType(ir.DoubleType(), [i64, i64, i64])
            f = builder.inttoptr(args[0], fnty.as_pointer())
            rest = [
                context.cast(builder, v, t, types.int64)
                for v, t in zip(args[1:], signature.args[1:], strict=True)
            ]
            return builder.call(f, rest)

        return sig, codegen


ENTRY_WORDS = 1
"""int64 words just before a law buffer: the address of its kernel's ``STEP_AT`` entry point
(``FastLaw`` writes it), so that ``run_step_at`` needs only the three integers of the entry
point itself (each argument of a call from Python costs numba's dispatcher ~30 ns)."""


@njit(cache=True)
def run_step_at(address: int, n: int, nk: int) -> float:
    """From Python: the law kernel on the buffer at ``address``, through the entry point whose
    address the word before the buffer holds. Three integers in, D out, nothing allocated."""
    fn = carray(_i64_pointer(address - 8 * ENTRY_WORDS), (ENTRY_WORDS,))[0]
    return call_step_at(fn, address, n, nk)


@njit(cache=True, inline="always")
def buffer_layout(n, nk):
    """Offsets (float64) in a law buffer for ``n`` joints and ``nk`` law constants:
    parameters P, constants K, packed state s = [q, q̇, x_d, ẋ_d, ẍ_d, p_tr, ṗ_tr], torque τ,
    workspace; and the total size."""
    o_p = 0
    o_k = o_p + (n + 1) * C.ROW
    o_s = o_k + nk
    o_t = o_s + 2 * n + 15
    o_w = o_t + n
    total = o_w + rows2(n)[-1] * max(LK, n)
    return o_p, o_k, o_s, o_t, o_w, total


@njit(cache=True, inline="always")
def _buffer_views(address, n, nk):
    o_p, o_k, o_s, o_t, o_w, total = buffer_layout(n, nk)
    P = carray(_f64_pointer(address + 8 * o_p), (n + 1, C.ROW))
    K = carray(_f64_pointer(address + 8 * o_k), (nk,))
    s = carray(_f64_pointer(address + 8 * o_s), (2 * n + 15,))
    tau = carray(_f64_pointer(address + 8 * o_t), (n,))
    ws = carray(_f64_pointer(address + 8 * o_w), (rows2(n)[-1], max(LK, n)))
    return P, K, s, tau, ws


@njit(cache=True, inline="always")
def uncounted_view(a):
    """A view of the C-contiguous float64 array ``a`` that numba does not reference-count (as the
    buffer's views): passed to a kernel that is not inlined, it costs no atomic increment and
    decrement per call. Valid while ``a`` lives (the caller holds it)."""
    return carray(_f64_pointer(a.ctypes.data), a.shape)


@njit(cache=True, inline="always")
def _unpack(s, n):
    return (
        s[0:n],
        s[n : 2 * n],
        s[2 * n : 2 * n + 3],
        s[2 * n + 3 : 2 * n + 6],
        s[2 * n + 6 : 2 * n + 9],
        s[2 * n + 9 : 2 * n + 12],
        s[2 * n + 12 : 2 * n + 15],
    )


@njit(cache=True, inline="always")
def buffer_arguments(address, n, nk):
    """The arguments of a law kernel, ``(P, K, q, q̇, x_d, ẋ_d, ẍ_d, p_tr, ṗ_tr, ws, τ)``, as
    views of the buffer at ``address`` (``buffer_layout``): the caller guarantees that it is a
    live, C-contiguous float64 buffer of that size."""
    P, K, s, tau, ws = _buffer_views(address, n, nk)
    q, qd, x_d, xd_d, xdd_d, p_tr, pd_tr = _unpack(s, n)
    return P, K, q, qd, x_d, xd_d, xdd_d, p_tr, pd_tr, ws, tau
