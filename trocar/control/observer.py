"""A model-based state observer, and a wrapper that runs any law on its estimates.

Finite differences of quantized, noisy encoder positions give velocities with σ ≈ √2·σ_q/T
(0.14 rad/s for the reference σ_q = 1e-4 rad at 1 kHz); a low-pass filter trades that noise for phase
lag at the control bandwidth. An observer that knows the dynamics and the torque it applied has no
such trade-off: it predicts the motion with the model and corrects it gently with the encoders.

Per joint j, the state is ``(q_j, q̇_j, d_j)``, ``d_j`` an unknown acceleration that absorbs model
errors (masses off by 20 %, unmodelled friction), modelled as a random walk. Prediction over one
control period T with the model acceleration ``a = A⁻¹(τ − b − g − friction)`` (Pinocchio's ABA
at the estimate, the torque applied during the period):

    q⁻ = q + T q̇ + ½T² (a + d),   q̇⁻ = q̇ + T (a + d),   d⁻ = d

and correction with the innovation ``ν = q_measured − q⁻``: ``x = x⁻ + K_j ν``, ``K_j`` the
steady-state Kalman gain of that linear per-joint model (``scipy.linalg.solve_discrete_are``), for
measurement noise ``σ_m`` (the encoder σ and quantization) and disturbance rate ``σ_d``. The
disturbance state makes the estimate unbiased under a constant model error (a plain α-β filter is
not). This is a standard design — a Kalman filter on a double integrator with a disturbance state,
driven by the rigid-body model (see e.g. Simon, *Optimal State Estimation*, 2006, ch. 7).

``ObservedLaw(law, observer)`` feeds the inner law the estimates instead of the measurements; it
is a ``ControlLaw`` like any other, so it drives a simulated plant or a real robot the same way.
With ``compensate_disturbance=True`` it also cancels the estimated model error, adding
``−A(q̂) d̄`` to the torque, ``d̄`` the estimated model error low-passed at
``compensation_cutoff_hz`` (a disturbance observer: the robot then accelerates as the model says
even when its masses are off, which removes most of the tracking error of a wrong gravity model;
the low-pass keeps the estimate's noise out of the torque).

With the midpoint prediction around a zero-order-hold compensated law
(``ObservedLaw(ZohCompensated(law, T), observer)``, ``trocar.control.zoh``), the midpoint
acceleration is taken, under the torque applied, at the state the inner law ran at on the
previous tick (``ZohCompensated.last_mid_state``),
``(q_s, q̇_s) = (q̂ + (T/2) q̂̇ + (T²/8) a_prev, q̂̇ + (T/2) a_prev)``, ``a_prev`` the model
acceleration under the torque held before (0 on the first tick), instead of at the prediction's
own midpoint ``(q̂ + (T/2) q̂̇ + (T²/8) (a + d), q̂̇ + (T/2) (a + d))``: the two differ by
``(T²/8) (a_prev − a − d)`` in position and ``(T/2) (a_prev − a − d)`` in velocity, far below
the encoder noise, and the compiled loop (``trocar.fast.loop_kernels.observer_update``) then
solves with the law's own factor of A(q_s) and its b + g instead of running a third forward
dynamics per tick.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike
from scipy.linalg import solve_discrete_are

from trocar.control.law import ControlLaw, ControlOutput, Reference
from trocar.control.zoh import ZohCompensated
from trocar.errors import ConfigurationError
from trocar.robot.protocol import Robot
from trocar.validate import number, vector

DEFAULT_TRACKING_INDEX = 0.1
"""Default tracking index λ = σ_d T² / σ_m of every joint (the ratio of the disturbance's effect
over one period to the measurement noise): σ_d = λ σ_m / T², i.e. 10.4 rad/s²/√s on a revolute
joint and 1.0 m/s²/√s on a prismatic one with the reference encoders at 1 kHz. Chosen on measurement:
on D2M2's reference paths with the reference noise it keeps the tracking error and D below 0.1 mm with a
torque increment below eq. (15)'s (``trocar compare``; ``benchmarks/best_law_tuning.py``)."""
MEASUREMENT_SIGMA_REVOLUTE = 1.04e-4
"""Default total measurement noise of a revolute joint [rad]: the reference encoders' Gaussian
noise (``trocar.sim.sensors.REVOLUTE_SIGMA``, 1e-4) and their quantization (2π/2¹⁶, uniform:
step/√12) in quadrature, to three digits (checked in ``tests/control/test_observer.py``)."""
MEASUREMENT_SIGMA_PRISMATIC = 1.0e-5
"""Default total measurement noise of a prismatic joint [m]: 1e-5 and the 1 µm quantization in
quadrature (+0.04 %), to two digits."""


def steady_state_gain(period: float, sigma_measurement: float, sigma_disturbance: float):
    """Kalman gain (3,) of the per-joint model (q, q̇, d) with measurement noise σ_m [joint unit]
    and disturbance random walk σ_d [joint unit/s²/√s]."""
    T = float(period)
    F = np.array([[1.0, T, 0.5 * T * T], [0.0, 1.0, T], [0.0, 0.0, 1.0]])
    H = np.array([[1.0, 0.0, 0.0]])
    # the disturbance random walk enters d, and through it q and q̇ (discretised white jerk)
    Q = sigma_disturbance**2 * np.array(
        [[T**5 / 20, T**4 / 8, T**3 / 6], [T**4 / 8, T**3 / 3, T**2 / 2], [T**3 / 6, T**2 / 2, T]]
    )
    R = np.array([[sigma_measurement**2]])
    P = solve_discrete_are(F.T, H.T, Q, R)  # prior covariance
    return (P @ H.T / (H @ P @ H.T + R)).ravel()


class ModelObserver:
    """Per-joint Kalman observer driven by the rigid-body model (module docstring).

    ``robot``: the controller's model. ``period`` [s]: the control period. ``sigma_measurement``
    [m, rad] per joint or scalar (None: the reference encoders). ``sigma_disturbance`` [joint unit/s²
    per √s], per joint or scalar: how fast the model error may change (larger: trusts the
    encoders more, follows model errors faster, passes more noise); None: from
    ``tracking_index`` (``DEFAULT_TRACKING_INDEX``), the same on every joint.
    ``friction``: include the model's friction in the prediction. ``prediction``: the model
    acceleration at the start of the period (``"euler"``, one ABA) or at its midpoint
    (``"midpoint"``, two ABA, exact for a constant jerk: the prediction error per period drops
    from O(T³·ȧ) to O(T⁴), so the disturbance state has less to absorb).
    """

    def __init__(
        self,
        robot: Robot,
        period: float = 1e-3,
        sigma_measurement: ArrayLike | None = None,
        sigma_disturbance: ArrayLike | None = None,
        friction: bool = True,
        prediction: str = "midpoint",
        tracking_index: float = DEFAULT_TRACKING_INDEX,
    ) -> None:
        period = number(period, "observer period [s]", positive=True)
        prismatic = np.array([j.is_prismatic for j in robot.description.joints])
        if sigma_measurement is None:
            sm = np.where(prismatic, MEASUREMENT_SIGMA_PRISMATIC, MEASUREMENT_SIGMA_REVOLUTE)
        else:
            sm = vector(
                sigma_measurement,
                "sigma_measurement [m, rad]",
                size=robot.nq,
                scalar=True,
                positive=True,
            )
        tracking_index = number(tracking_index, "tracking_index", positive=True)
        if sigma_disturbance is None:
            sigma_disturbance = tracking_index * sm / period**2
        sd = vector(
            sigma_disturbance,
            "sigma_disturbance [m/s², rad/s² per √s]",
            size=robot.nq,
            scalar=True,
            positive=True,
        )
        if prediction not in ("euler", "midpoint"):
            raise ConfigurationError(
                f"prediction must be 'euler' or 'midpoint', got {prediction!r}"
            )
        self.prediction = prediction
        self.robot = robot
        self.period = float(period)
        self.sigma_measurement = sm
        self.sigma_disturbance = sd
        self.friction = bool(friction)
        self.gain = np.array(
            [steady_state_gain(self.period, m, d) for m, d in zip(sm, sd, strict=True)]
        )  # (nq, 3)
        self.reset()

    def reset(self) -> None:
        self.q: np.ndarray | None = None
        self.qd = np.zeros(self.robot.nq)
        self.d = np.zeros(self.robot.nq)
        self.innovation = np.zeros(self.robot.nq)
        """Last ``q_measured − q⁻`` [m, rad]: what the prediction missed."""

    def describe(self) -> dict:
        return {
            "type": "ModelObserver",
            "period_s": self.period,
            "sigma_measurement": self.sigma_measurement.tolist(),
            "sigma_disturbance": self.sigma_disturbance.tolist(),
            "friction": self.friction,
            "prediction": self.prediction,
            "gain": self.gain.tolist(),
        }

    def update(
        self,
        q_measured: np.ndarray,
        tau_applied: np.ndarray | None,
        qd_initial: np.ndarray | None = None,
        mid_state: tuple[np.ndarray, np.ndarray] | None = None,
    ) -> tuple[np.ndarray, np.ndarray]:
        """One period: predict with ``tau_applied`` (held during the period that just ended),
        correct with ``q_measured``; returns the estimates (q̂, q̂d). The first call initialises
        the estimate at the measurement (velocity ``qd_initial``, zero when None).
        ``mid_state``: ``(q, q̇)`` [m, rad; m/s, rad/s] at which the midpoint prediction takes its
        midpoint acceleration instead of its own midpoint (``ObservedLaw`` passes the state a
        zero-order-hold compensated law ran at; module docstring); unused by ``"euler"``."""
        q_m = np.asarray(q_measured, dtype=float)
        if self.q is None:
            self.q = q_m.copy()
            self.qd = np.zeros_like(q_m) if qd_initial is None else np.array(qd_initial, float)
            return self.q.copy(), self.qd.copy()
        if tau_applied is None:
            raise ConfigurationError(
                "the observer needs the torque applied during the last period: tau_applied may "
                "be None only on the first update after reset()"
            )
        T = self.period
        fd = self.robot.forward_dynamics
        acc0 = fd(self.q, self.qd, tau_applied, with_friction=self.friction)
        if self.prediction == "midpoint":
            # exact for a constant jerk: q̇⁻ = q̇ + T a(T/2), q⁻ = q + T q̇ + T² (a(0) + 2 a(T/2)) / 6
            if mid_state is None:
                q_mid = self.q + 0.5 * T * self.qd + 0.125 * T * T * (acc0 + self.d)
                qd_mid = self.qd + 0.5 * T * (acc0 + self.d)
            else:
                q_mid, qd_mid = mid_state
            acc_mid = fd(q_mid, qd_mid, tau_applied, with_friction=self.friction)
            q_pred = self.q + T * self.qd + T * T * ((acc0 + 2.0 * acc_mid) / 6.0 + 0.5 * self.d)
            qd_pred = self.qd + T * (acc_mid + self.d)
        else:
            a = acc0 + self.d
            q_pred = self.q + T * self.qd + 0.5 * T * T * a
            qd_pred = self.qd + T * a
        nu = q_m - q_pred
        self.innovation = nu
        K = self.gain
        self.q = q_pred + K[:, 0] * nu
        self.qd = qd_pred + K[:, 1] * nu
        self.d = self.d + K[:, 2] * nu
        return self.q.copy(), self.qd.copy()


class ObservedLaw(ControlLaw):
    """Run ``law`` on the estimates of ``observer`` instead of the raw measurements; around a
    ``ZohCompensated`` law, the midpoint prediction is taken at that law's last state (module
    docstring)."""

    def __init__(
        self,
        law: ControlLaw,
        observer: ModelObserver,
        compensate_disturbance: bool = False,
        compensation_cutoff_hz: float = 2.0,
    ) -> None:
        super().__init__(law.robot, law.tau_limit)
        compensation_cutoff_hz = number(
            compensation_cutoff_hz, "compensation_cutoff_hz [Hz]", positive=True
        )
        if isinstance(law, ZohCompensated) and abs(law.period - observer.period) > 1e-12 * (
            law.period
        ):
            raise ConfigurationError(
                f"the observer's period ({observer.period} s) and the zero-order-hold "
                f"compensation's ({law.period} s) differ: around a zero-order-hold law the "
                "observer takes its midpoint where that law ran, which needs one control period"
            )
        self.law = law
        self.observer = observer
        self.compensate_disturbance = bool(compensate_disturbance)
        self.compensation_cutoff_hz = float(compensation_cutoff_hz)
        tc = 1.0 / (2.0 * np.pi * self.compensation_cutoff_hz)
        self._blend = observer.period / (tc + observer.period)
        self._d_filtered = np.zeros(law.robot.nq)
        self.name = f"{law.name}+{'dob' if compensate_disturbance else 'observer'}"
        self._tau_prev: np.ndarray | None = None

    def reset(self) -> None:
        self.law.reset()
        self.observer.reset()
        self._tau_prev = None
        self._d_filtered = np.zeros(self.robot.nq)

    def parameters(self) -> dict:
        return {
            "name": self.name,
            "inner": self.law.parameters(),
            "observer": self.observer.describe(),
        }

    def compute(self, q: np.ndarray, qd: np.ndarray, ref: Reference) -> ControlOutput:
        if self._tau_prev is None:
            q_hat, qd_hat = self.observer.update(q, None, qd_initial=qd)
        else:
            # around a zero-order-hold compensated law: the midpoint where that law ran
            mid = self.law.last_mid_state if isinstance(self.law, ZohCompensated) else None
            q_hat, qd_hat = self.observer.update(q, self._tau_prev, mid_state=mid)
        out = self.law.compute(q_hat, qd_hat, ref)
        if self.compensate_disturbance:
            self._d_filtered += self._blend * (self.observer.d - self._d_filtered)
            tau = out.tau_unsaturated - self.robot.mass_matrix(q_hat) @ self._d_filtered
            tau_sat, n = self.saturate(tau)
            out = out._replace(tau=tau_sat, tau_unsaturated=tau, n_saturated=n)
        self._tau_prev = out.tau.copy()
        return out
