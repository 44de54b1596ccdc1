"""The geometric, kinematic and dynamic models of a ``SymbolicChain``, as straight-line programs.

Notation (Khalil & Dombre, "Modeling, identification and control of robots", ch. 9): frame j is
placed in frame j−1 by ``R_j`` (3×3) and ``P_j`` (origin of j in j−1); ``ω_j``, ``ω̇_j`` the angular
velocity and acceleration of link j and ``V̇_j`` the acceleration of its origin, all in frame j,
gravity entering as ``V̇_0 = −g``; ``F_j``, ``N_j`` the inertial force and moment about the origin of
frame j; ``f_j``, ``n_j`` the force and moment link j−1 applies on link j.

Customised Newton–Euler (forward recursion, then backward):

    ωi_j = R_jᵀ ω_{j−1}                     ω_j  = ωi_j + σ̄_j q̇_j z
    ω̇_j  = R_jᵀ ω̇_{j−1} + σ̄_j (q̈_j z + ωi_j × q̇_j z)
    V̇_j  = R_jᵀ (V̇_{j−1} + ω̇_{j−1} × P_j + ω_{j−1} × (ω_{j−1} × P_j)) + σ_j (q̈_j z + 2 ωi_j × q̇_j z)
    F_j  = M_j V̇_j + ω̇_j × MS_j + ω_j × (ω_j × MS_j)
    N_j  = J_j ω̇_j + ω_j × (J_j ω_j) + MS_j × V̇_j
    f_j  = F_j + R_{j+1} f_{j+1}            n_j = N_j + R_{j+1} n_{j+1} + P_{j+1} × R_{j+1} f_{j+1}
    Γ_j  = (σ_j f_j + σ̄_j n_j) · z + IA_j q̈_j + FV_j q̇_j + FS_j sign(q̇_j)

J_j is the inertia about the origin of frame j and MS_j the first moments (SYMORO's standard
parameters). The inertia matrix comes from composite links (the composite body of links j..n
seen from frame j) and the identification model from the same forward recursion, one backward
recursion per base parameter. Every intermediate result is a named variable
(``trocar.symbolic.program``); the functions keep only the variables they need.
"""

from __future__ import annotations

from collections.abc import Sequence

import sympy as sp

from trocar.symbolic.chain import SymbolicChain
from trocar.symbolic.program import Function, Program

__all__ = ["Models", "cross", "transfer_inertia"]

ZERO = sp.Integer(0)

Vec = Sequence[sp.Expr]
"""A 3-vector of expressions."""
Mat3 = Sequence[Sequence[sp.Expr]]
"""A 3×3 matrix of expressions, by rows."""
Placement = tuple[Mat3, Vec]
"""``(R_j, P_j)``: the rotation and origin of frame j in frame j−1."""
Wrench = tuple[Vec, Vec]
"""``(F, N)``: force and moment about a frame's origin."""


def cross(a: Vec, b: Vec) -> list[sp.Expr]:
    return [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]]


def _matvec(R: Mat3, v: Vec) -> list[sp.Expr]:
    return [R[i][0] * v[0] + R[i][1] * v[1] + R[i][2] * v[2] for i in range(3)]


def _matTvec(R: Mat3, v: Vec) -> list[sp.Expr]:
    return [R[0][i] * v[0] + R[1][i] * v[1] + R[2][i] * v[2] for i in range(3)]


def _sym3(J: Vec) -> list[list[sp.Expr]]:
    """Symmetric 3×3 from (XX, XY, XZ, YY, YZ, ZZ)."""
    xx, xy, xz, yy, yz, zz = J
    return [[xx, xy, xz], [xy, yy, yz], [xz, yz, zz]]


def transfer_inertia(
    J: Vec | Mat3, MS: Vec, M: sp.Expr, R: Mat3, p: Vec
) -> tuple[list[list[sp.Expr]], list[sp.Expr], sp.Expr]:
    """Standard parameters of a body given in frame k, expressed in frame k−1 where frame k sits
    at rotation ``R`` and origin ``p``: ``(J', MS', M)`` with J about the new origin.

    ``MS' = R MS + M p``; ``J' = R J Rᵀ + M (pᵀp 1 − p pᵀ) + 2 (pᵀ R MS) 1 − (R MS) pᵀ − p (R MS)ᵀ``
    (the parallel-axis theorem for an origin that is not the centre of mass). Used for composite
    links and for the regrouping of the base parameters.
    """
    Jm = J if isinstance(J[0], list | tuple) else _sym3(J)
    RJ = [[sum(R[i][k] * Jm[k][m] for k in range(3)) for m in range(3)] for i in range(3)]
    RJRt = [[sum(RJ[i][m] * R[l][m] for m in range(3)) for l in range(3)] for i in range(3)]
    rms = _matvec(R, MS)
    pp = p[0] ** 2 + p[1] ** 2 + p[2] ** 2
    prms = p[0] * rms[0] + p[1] * rms[1] + p[2] * rms[2]
    Jn = [
        [
            RJRt[i][l]
            + M * ((pp if i == l else 0) - p[i] * p[l])
            + (2 * prms if i == l else 0)
            - rms[i] * p[l]
            - p[i] * rms[l]
            for l in range(3)
        ]
        for i in range(3)
    ]
    MSn = [rms[i] + M * p[i] for i in range(3)]
    return Jn, MSn, M


class Models:
    """Builds every model of ``chain`` as ``Function`` objects (see ``functions``)."""

    def __init__(self, chain: SymbolicChain) -> None:
        self.chain = chain
        self.n = chain.n

    # -- joint frames ------------------------------------------------------------------------
    def _trig(self, prog: Program, j: int):
        qj = self.chain.q(j)
        return prog.let(f"S{j}", sp.sin(qj)), prog.let(f"C{j}", sp.cos(qj))

    def _frame(self, prog: Program, j: int):
        """``(R_j, P_j)`` of joint j at q (entries named ``R{j}_{row}{col}`` where not trivial)."""
        joint = self.chain.joints[j - 1]
        R0, p0 = joint.R0, joint.p0
        if joint.prismatic:
            qj = self.chain.q(j)
            R = [list(row) for row in R0]
            p = [prog.let(f"P{j}{a}", p0[i] + R0[i][2] * qj) for i, a in enumerate("xyz")]
            return R, p
        S, C = self._trig(prog, j)
        R = [
            [
                prog.let(f"R{j}_{i}0", R0[i][0] * C + R0[i][1] * S),
                prog.let(f"R{j}_{i}1", -R0[i][0] * S + R0[i][1] * C),
                R0[i][2],
            ]
            for i in range(3)
        ]
        return R, list(p0)

    def _frames(self, prog: Program):
        return [None] + [self._frame(prog, j) for j in range(1, self.n + 1)]

    # -- geometric and kinematic models (base frame) -----------------------------------------
    def _poses(self, prog: Program):
        """Rotation and origin of frames 1..n and the tool in the base frame."""
        frames = self._frames(prog)
        Rb = [[sp.Integer(int(i == k)) for k in range(3)] for i in range(3)]
        pb = [ZERO, ZERO, ZERO]
        poses = []
        for j in range(1, self.n + 2):
            R, p = (self.chain.tool_R, self.chain.tool_p) if j == self.n + 1 else frames[j]
            name = "T" if j == self.n + 1 else f"{j}"
            pn = [
                prog.let(f"P0{name}{a}", pb[i] + sum(Rb[i][k] * p[k] for k in range(3)))
                for i, a in enumerate("xyz")
            ]
            Rn = [
                [
                    prog.let(f"R0{name}_{i}{m}", sum(Rb[i][k] * R[k][m] for k in range(3)))
                    for m in range(3)
                ]
                for i in range(3)
            ]
            Rb, pb = Rn, pn
            poses.append((Rn, pn))
        return poses

    def link_transforms(self) -> Function:
        prog = Program(self.chain.reserved_names())
        poses = self._poses(prog)
        out = []
        for R, p in poses:
            for i in range(3):
                out += [R[i][0], R[i][1], R[i][2], p[i]]
            out += [0, 0, 0, 1]
        return prog.function(
            "link_transforms",
            "Frames 1..n and the tool frame in the base frame, (n+1, 4, 4) homogeneous [m].",
            ("q",),
            (self.n + 1, 4, 4),
            out,
        )

    def tip_position(self) -> Function:
        prog = Program(self.chain.reserved_names())
        _, p = self._poses(prog)[-1]
        return prog.function(
            "tip_position", "Tip position in the base frame (3,) [m].", ("q",), (3,), p
        )

    def tip_jacobian(self) -> Function:
        prog = Program(self.chain.reserved_names())
        poses = self._poses(prog)
        tip = poses[-1][1]
        cols = []
        for j in range(1, self.n + 1):
            R, p = poses[j - 1]
            z = [R[0][2], R[1][2], R[2][2]]
            if self.chain.joints[j - 1].prismatic:
                cols.append(z)
            else:
                r = [prog.let(f"L{j}{a}", tip[i] - p[i]) for i, a in enumerate("xyz")]
                cols.append(cross(z, r))
        out = [cols[j][i] for i in range(3) for j in range(self.n)]
        return prog.function(
            "tip_jacobian",
            "3×nq linear Jacobian of the tip in the base frame: ẋ = J q̇ [m/s per joint unit].",
            ("q",),
            (3, self.n),
            out,
        )

    def tip_bias_acceleration(self) -> Function:
        """J̇q̇: the forward recursion at q̈ = 0 without gravity, the tip point's acceleration
        rotated to the base frame."""
        prog = Program(self.chain.reserved_names())
        frames = self._frames(prog)
        w, wd, vd = self._forward(prog, frames, qdd=False, gravity=False)
        n = self.n
        p = list(self.chain.tool_p)
        a_local = [
            vd[n][i] + c1 + c2
            for i, (c1, c2) in enumerate(
                zip(cross(wd[n], p), cross(w[n], cross(w[n], p)), strict=True)
            )
        ]
        a_local = prog.vector("AT", a_local)
        R0n = self._poses(prog)[n - 1][0]
        out = _matvec(R0n, a_local)
        return prog.function(
            "tip_bias_acceleration",
            "J̇ q̇: the tip's classical linear acceleration at zero joint acceleration, base "
            "frame [m/s²].",
            ("q", "qd"),
            (3,),
            out,
        )

    # -- Newton–Euler ------------------------------------------------------------------------
    def _forward(
        self,
        prog: Program,
        frames: Sequence[Placement],
        qd: bool = True,
        qdd: bool = True,
        gravity: bool = True,
    ) -> tuple[list[Vec], list[Vec], list[Vec]]:
        """``ω``, ``ω̇``, ``V̇`` of links 0..n in their own frames (lists indexed by j)."""
        w: list[Vec] = [[ZERO] * 3]
        wd: list[Vec] = [[ZERO] * 3]
        vd: list[Vec] = [[-g for g in self.chain.gravity] if gravity else [ZERO] * 3]
        for j in range(1, self.n + 1):
            R, p = frames[j]
            sigma = self.chain.joints[j - 1].sigma
            qdj = self.chain.qd(j) if qd else ZERO
            qddj = self.chain.qdd(j) if qdd else ZERO
            wi = prog.vector(f"WI{j}", _matTvec(R, w[j - 1]))
            wz = [wi[1] * qdj, -wi[0] * qdj, ZERO]  # ωi × q̇ z
            if sigma == 0:
                wj = prog.vector(f"W{j}", [wi[0], wi[1], wi[2] + qdj])
                wdj = prog.vector(
                    f"WP{j}", [a + b for a, b in zip(_matTvec(R, wd[j - 1]), wz, strict=True)]
                )
                wdj[2] = prog.let(f"WP{j}z", wdj[2] + qddj)
            else:
                wj = wi
                wdj = prog.vector(f"WP{j}", _matTvec(R, wd[j - 1]))
            u = [
                a + b
                for a, b in zip(
                    cross(wd[j - 1], p), cross(w[j - 1], cross(w[j - 1], p)), strict=True
                )
            ]
            u = prog.vector(f"U{j}", [vd[j - 1][i] + u[i] for i in range(3)])
            vdj = _matTvec(R, u)
            if sigma == 1:
                vdj = [vdj[0] + 2 * wz[0], vdj[1] + 2 * wz[1], vdj[2] + qddj]
            vdj = prog.vector(f"VP{j}", vdj)
            w.append(wj)
            wd.append(wdj)
            vd.append(vdj)
        return w, wd, vd

    def _link_wrench(self, prog: Program, j: int, w: Vec, wd: Vec, vd: Vec) -> Wrench:
        """``(F_j, N_j)`` with the robot file's parameters (zeros not written)."""
        c = self.chain
        MS = [c.nominal(k, j) for k in ("MX", "MY", "MZ")]
        M = c.nominal("M", j)
        J = _sym3([c.nominal(k, j) for k in ("XX", "XY", "XZ", "YY", "YZ", "ZZ")])
        ums = [a + b for a, b in zip(cross(wd, MS), cross(w, cross(w, MS)), strict=True)]
        F = prog.vector(f"F{j}", [M * vd[i] + ums[i] for i in range(3)])
        Jw = prog.vector(f"JW{j}", _matvec(J, w))
        N = [a + b + m for a, b, m in zip(_matvec(J, wd), cross(w, Jw), cross(MS, vd), strict=True)]
        return F, prog.vector(f"N{j}", N)

    def _backward(
        self,
        prog: Program,
        frames: Sequence[Placement],
        wrenches: Sequence[Wrench],
        tag: str = "",
    ) -> list[sp.Expr]:
        """Joint forces Γ_1..Γ_n (without rotor inertia and friction) from the wrenches of links
        1..n (``wrenches[j - 1]``)."""
        n = self.n
        tau = [ZERO] * (n + 1)
        outboard: Wrench | None = None
        for j in range(n, 0, -1):
            F, N = wrenches[j - 1]
            if outboard is None:
                f, m = F, N
            else:
                f_next, n_next = outboard
                R, p = frames[j + 1]
                rf = prog.vector(f"FD{tag}{j + 1}", _matvec(R, f_next))
                f = [F[i] + rf[i] for i in range(3)]
                m = [a + b + c for a, b, c in zip(N, _matvec(R, n_next), cross(p, rf), strict=True)]
            f = prog.vector(f"E{tag}{j}", f)
            m = prog.vector(f"NT{tag}{j}", m)
            tau[j] = f[2] if self.chain.joints[j - 1].prismatic else m[2]
            outboard = (f, m)
        return tau[1:]

    def _rotor_and_friction(self, j: int, qdd: bool = True, friction: bool = True) -> sp.Expr:
        c = self.chain
        out = c.nominal("IA", j) * c.qdd(j) if qdd else ZERO
        if friction:
            out = out + c.nominal("FV", j) * c.qd(j) + c.nominal("FS", j) * sp.sign(c.qd(j))
        return out

    def _newton_euler(
        self, prog: Program, qd: bool = True, qdd: bool = True, gravity: bool = True
    ) -> list[sp.Expr]:
        """Γ (rotor inertia and friction left out) by the customised Newton–Euler algorithm;
        ``qd`` / ``qdd`` / ``gravity`` False: those terms are exact zeros."""
        frames = self._frames(prog)
        w, wd, vd = self._forward(prog, frames, qd=qd, qdd=qdd, gravity=gravity)
        wrenches = [self._link_wrench(prog, j, w[j], wd[j], vd[j]) for j in range(1, self.n + 1)]
        return self._backward(prog, frames, wrenches)

    def inverse_dynamics(self) -> Function:
        prog = Program(self.chain.reserved_names())
        tau = self._newton_euler(prog)
        out = [t + self._rotor_and_friction(j) for j, t in enumerate(tau, start=1)]
        return prog.function(
            "inverse_dynamics",
            "Γ = A(q) q̈ + b(q, q̇) + g(q) + FV q̇ + FS sign(q̇) [N, N·m] (rotor inertias in A).",
            ("q", "qd", "qdd"),
            (self.n,),
            out,
        )

    def gravity(self) -> Function:
        prog = Program(self.chain.reserved_names())
        out = self._newton_euler(prog, qd=False, qdd=False)
        return prog.function(
            "gravity", "g(q): joint forces that hold the robot against gravity [N, N·m].",
            ("q",), (self.n,), out,
        )  # fmt: skip

    def coriolis(self) -> Function:
        prog = Program(self.chain.reserved_names())
        out = self._newton_euler(prog, qdd=False, gravity=False)
        return prog.function(
            "coriolis", "b(q, q̇): Coriolis and centrifugal joint forces [N, N·m].",
            ("q", "qd"), (self.n,), out,
        )  # fmt: skip

    def friction(self) -> Function:
        prog = Program(self.chain.reserved_names())
        out = [self._rotor_and_friction(j, qdd=False) for j in range(1, self.n + 1)]
        return prog.function(
            "friction", "FV q̇ + FS sign(q̇): joint friction [N, N·m].", ("qd",), (self.n,), out
        )

    def inertia_matrix(self) -> Function:
        """A(q) by composite links: the composite body j..n in frame j, ``transfer_inertia``."""
        prog = Program(self.chain.reserved_names())
        A = self._inertia_matrix(prog, self._frames(prog))
        n = self.n
        return prog.function(
            "inertia_matrix",
            "A(q): joint-space inertia, rotor inertias included, symmetric (nq, nq) [kg, kg·m²].",
            ("q",),
            (n, n),
            [A[i][k] for i in range(n) for k in range(n)],
        )

    def dynamics_terms(self) -> Function:
        """A(q) and b(q, q̇) + g(q) in one program: what a forward dynamics needs, with the
        joint frames (their sines and cosines) computed once for both."""
        prog = Program(self.chain.reserved_names())
        frames = self._frames(prog)
        A = self._inertia_matrix(prog, frames)
        w, wd, vd = self._forward(prog, frames, qdd=False)
        wrenches = [self._link_wrench(prog, j, w[j], wd[j], vd[j]) for j in range(1, self.n + 1)]
        h = self._backward(prog, frames, wrenches)
        n = self.n
        return prog.function(
            "dynamics_terms",
            "Rows 0..nq-1: A(q) (``inertia_matrix``); row nq: b(q, q̇) + g(q) (``coriolis`` + "
            "``gravity``; no friction), (nq + 1, nq) [kg, kg·m²; N, N·m].",
            ("q", "qd"),
            (n + 1, n),
            [A[i][k] for i in range(n) for k in range(n)] + list(h),
        )

    def _inertia_matrix(self, prog: Program, frames: Sequence) -> list[list[sp.Expr]]:
        """A(q) as nested lists, its composite-link assignments added to ``prog``."""
        c = self.chain
        n = self.n
        comp: list = [None] * (n + 2)
        for j in range(n, 0, -1):
            J = _sym3([c.nominal(k, j) for k in ("XX", "XY", "XZ", "YY", "YZ", "ZZ")])
            MS = [c.nominal(k, j) for k in ("MX", "MY", "MZ")]
            M = c.nominal("M", j)
            if comp[j + 1] is not None:
                Jc, MSc, Mc = comp[j + 1]
                R, p = frames[j + 1]
                Jt, MSt, Mt = transfer_inertia(Jc, MSc, Mc, R, p)
                J = [[J[i][k] + Jt[i][k] for k in range(3)] for i in range(3)]
                MS = [MS[i] + MSt[i] for i in range(3)]
                M = M + Mt
            J = [
                [prog.let(f"JC{j}_{i}{k}", J[min(i, k)][max(i, k)]) for k in range(3)]
                for i in range(3)
            ]
            MS = prog.vector(f"MSC{j}", MS)
            M = prog.let(f"MC{j}", M)
            comp[j] = (J, MS, M)
        A = [[ZERO] * n for _ in range(n)]
        for j in range(1, n + 1):
            J, MS, M = comp[j]
            if c.joints[j - 1].prismatic:
                f, m = [ZERO, ZERO, M], [MS[1], -MS[0], ZERO]
            else:
                f, m = [-MS[1], MS[0], ZERO], [J[0][2], J[1][2], J[2][2]]
            A[j - 1][j - 1] = (f[2] if c.joints[j - 1].prismatic else m[2]) + c.nominal("IA", j)
            for i in range(j - 1, 0, -1):
                R, p = frames[i + 1]
                f_new = prog.vector(f"AF{j}_{i}", _matvec(R, f))
                m = prog.vector(
                    f"AN{j}_{i}",
                    [a + b for a, b in zip(_matvec(R, m), cross(p, f_new), strict=True)],
                )
                f = f_new
                A[i - 1][j - 1] = f[2] if c.joints[i - 1].prismatic else m[2]
                A[j - 1][i - 1] = A[i - 1][j - 1]
        return A

    # -- identification model ----------------------------------------------------------------
    def regressor(self, columns: Sequence[tuple[int, str]]) -> Function:
        """Γ = W(q, q̇, q̈) β: one column per ``(link, standard parameter)`` of ``columns``."""
        c = self.chain
        n = self.n
        prog = Program(c.reserved_names())
        frames = self._frames(prog)
        w, wd, vd = self._forward(prog, frames)
        W = [[ZERO] * len(columns) for _ in range(n)]
        for col, (j, key) in enumerate(columns):
            if key == "IA":
                W[j - 1][col] = c.qdd(j)
                continue
            if key == "FV":
                W[j - 1][col] = c.qd(j)
                continue
            if key == "FS":
                W[j - 1][col] = sp.sign(c.qd(j))
                continue
            F, N = _unit_wrench(key, w[j], wd[j], vd[j])
            tag = f"{key}{j}_"
            f, m = prog.vector(f"E{tag}{j}", F), prog.vector(f"NT{tag}{j}", N)
            W[j - 1][col] = f[2] if c.joints[j - 1].prismatic else m[2]
            for i in range(j - 1, 0, -1):
                R, p = frames[i + 1]
                rf = prog.vector(f"E{tag}{i}", _matvec(R, f))
                m = prog.vector(
                    f"NT{tag}{i}", [a + b for a, b in zip(_matvec(R, m), cross(p, rf), strict=True)]
                )
                f = rf
                W[i - 1][col] = f[2] if c.joints[i - 1].prismatic else m[2]
        out = [W[i][k] for i in range(n) for k in range(len(columns))]
        return prog.function(
            "regressor",
            "W(q, q̇, q̈), (nq, nb): Γ = W β with β the base parameters (base_parameters()).",
            ("q", "qd", "qdd"),
            (n, len(columns)),
            out,
        )


def _unit_wrench(key: str, w: Vec, wd: Vec, vd: Vec) -> Wrench:
    """``(F, N)`` of a link whose only non-zero standard parameter is ``key`` = 1."""
    zero = [ZERO] * 3
    if key == "M":
        return list(vd), zero
    if key in ("MX", "MY", "MZ"):
        e = [sp.Integer(int(key == k)) for k in ("MX", "MY", "MZ")]
        F = [a + b for a, b in zip(cross(wd, e), cross(w, cross(w, e)), strict=True)]
        return F, cross(e, vd)
    names = ("XX", "XY", "XZ", "YY", "YZ", "ZZ")
    J = _sym3([sp.Integer(int(k == key)) for k in names])
    Jw = _matvec(J, w)
    N = [a + b for a, b in zip(_matvec(J, wd), cross(w, Jw), strict=True)]
    return zero, N
