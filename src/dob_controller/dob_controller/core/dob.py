"""Disturbance observer-based altitude/attitude controller, eq. (13)-(18).

Sliding variable (13):   sigma = e_dot + Lambda s(e)
Control law (15):        u = B^-1 [-K sigma - zeta - f + xi_sp_ddot - d_hat]
Observer (17)-(18):      d_hat = mu + Gamma sigma
                         mu_dot = -Gamma mu - Gamma [f - xi_sp_ddot + B u + zeta + Gamma sigma]
with zeta = Lambda d/dt s(e), which makes sigma_dot = -K sigma + d_tilde
(d_tilde = d - d_hat) and d_tilde_dot = d_dot - Gamma d_tilde.

The saturating term s(e) and its exact derivative (DESIGN.md, Known traps):

* ``vector`` (eq. (13) as printed): s(e) = e n^-1/2 with n = e^T e + 1 over
  all four channels. Exact derivative: e_dot n^-1/2 - e (e^T e_dot) n^-3/2.
  The paper's eq. (16), e_dot n^-3/2, is wrong for this form.
* ``per_channel`` (default): s_i(e) = e_i (e_i^2 + 1)^-1/2 for each channel
  alone. Its exact derivative is e_dot_i (e_i^2 + 1)^-3/2, which is the
  paper's eq. (16) read per channel, and the Lyapunov argument of eq. (22)-(25)
  holds with V summed over channels. We default to it because the vector form
  couples metres of altitude error with radians of attitude error: a 2 m climb
  error would cut the attitude gain by sqrt(5).

Discretisation: mu is integrated with forward Euler at the control rate,
stable and non-oscillating for Gamma dt < 1 (checked by DobGains). The
observer is fed the *achieved* u after motor saturation, so saturation does
not wind up d_hat.

Two extensions beyond the paper, both off with ``attitude_model='paper'`` and
``actuator_lag_s=0``:

* ``attitude_model='rigid_body'`` replaces the decoupled eq. (3) attitude
  terms by the exact Euler-angle dynamics of a rigid body
  (model.rigid_body_attitude_model), so B is a full 3x3 block and d_hat no
  longer has to absorb the kinematic coupling at large angles.
* ``actuator_lag_s`` > 0 feeds the observer the first-order-lagged u the
  rotors actually produce instead of the command. Without it, the rotor lag
  appears to the observer as a fast disturbance and K + Gamma is limited to
  about 70/s before the loop oscillates (bench sweep); with it Gamma can be
  raised to track eq. (28)'s 1 Hz terms within a few percent.

A third, ``disturbance_filter_hz`` (per channel, 0 = off: the paper's law), low-passes the
d_hat that eq. (15) cancels, d_c = d_hat / (1 + s / (2 pi f_c)); the observer itself still
runs eq. (18) unfiltered. Why: d_hat = mu + Gamma sigma carries Gamma sigma straight into u,
so u sees the state estimate's noise through K + Gamma (70/s on z: 2.68 kg x 70/s x the
velocity noise, plus Lambda times the position noise), which made u1 swing by 3.3 N RMS above
5 Hz on the reality profile. Since d_hat_dot = -Gamma (d_hat - d) whatever u is (the observer
is fed the u the rotors produce), the filter does not close a new loop: d_c follows a
disturbance through the two first-order lags 1/Gamma and 1/(2 pi f_c) (their mean delay is
the sum of the time constants: 17 + 80 ms on z at the default 2 Hz), and sigma_dot = -K sigma +
(d - d_c) keeps its steady state at zero. The cost is a slower rejection of fast disturbances.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from precland_common.core.rotations import wrap_angle_rad
from precland_common.core.validation import (
    ParameterError,
    require_all_positive,
    require_non_negative,
    require_positive,
)
from precland_common.core.vehicle import Mixer, VehicleParams

from dob_controller.core.model import model_b, model_f, rigid_body_attitude_model
from dob_controller.core.types import AltAttState, ControlOutput, Reference

NORMALISATIONS = ("per_channel", "vector")
ATTITUDE_MODELS = ("paper", "rigid_body")


def _four(values) -> tuple:
    return tuple(float(v) for v in values)


@dataclass(frozen=True)
class DobGains:
    """Per-channel gains, order [z, roll, pitch, yaw]. Units 1/s."""

    # Tuned on bench/dob_paper_sim.py (README). Remark 1's Lambda 0.8-1.2 leaves
    # the attitude error with a 1 s time constant on this plant (0.5 deg error
    # after take-off); 4/s settles it within the paper's 0.2 deg.
    lambda_per_s: tuple = (1.0, 4.0, 4.0, 4.0)
    k_per_s: tuple = (10.0, 20.0, 20.0, 20.0)
    gamma_per_s: tuple = (60.0, 120.0, 120.0, 120.0)  # >> 2 pi for eq. (28)'s 1 Hz terms
    normalisation: str = "per_channel"
    attitude_model: str = "rigid_body"
    actuator_lag_s: float = 0.03
    # First-order low-pass of the d_hat the control law uses, per channel (Hz); 0 = d_hat as it is.
    disturbance_filter_hz: tuple = (2.0, 0.0, 0.0, 0.0)
    rate_hz: float = 400.0

    def __post_init__(self):
        for name in ("lambda_per_s", "k_per_s", "gamma_per_s"):
            values = _four(getattr(self, name))
            if len(values) != 4:
                raise ParameterError(name, f"needs 4 values [z, roll, pitch, yaw], got {len(values)}")
            object.__setattr__(self, name, values)
            require_all_positive(name, values)
        require_positive("rate_hz", self.rate_hz)
        require_non_negative("actuator_lag_s", self.actuator_lag_s)
        cutoffs = _four(self.disturbance_filter_hz)
        if len(cutoffs) != 4:
            raise ParameterError("disturbance_filter_hz",
                                 f"needs 4 values [z, roll, pitch, yaw], got {len(cutoffs)}")
        object.__setattr__(self, "disturbance_filter_hz", cutoffs)
        for i, hz in enumerate(cutoffs):
            require_non_negative(f"disturbance_filter_hz[{i}]", hz)
            if hz >= self.rate_hz / 2.0:
                raise ParameterError(f"disturbance_filter_hz[{i}]",
                                     f"{hz} Hz is at or beyond the Nyquist rate of rate_hz={self.rate_hz}")
        if self.attitude_model not in ATTITUDE_MODELS:
            raise ParameterError("attitude_model",
                                 f"must be one of {ATTITUDE_MODELS}, got {self.attitude_model!r}")
        if self.normalisation not in NORMALISATIONS:
            raise ParameterError("normalisation",
                                 f"must be one of {NORMALISATIONS}, got {self.normalisation!r}")
        dt_s = 1.0 / self.rate_hz
        for i, gamma in enumerate(self.gamma_per_s):
            if gamma * dt_s >= 1.0:
                raise ParameterError(
                    f"gamma_per_s[{i}]",
                    f"Gamma * dt = {gamma * dt_s:.3f} >= 1: the discrete observer would "
                    f"oscillate or diverge at rate_hz={self.rate_hz}")


def tracking_error(xi: np.ndarray, xi_sp: np.ndarray) -> np.ndarray:
    """e = xi - xi_sp (eq. (7)) with the yaw error wrapped to [-pi, pi)."""
    e = np.asarray(xi, dtype=float) - np.asarray(xi_sp, dtype=float)
    e[3] = wrap_angle_rad(e[3])
    return e


def sliding_terms(e: np.ndarray, e_dot: np.ndarray, lam: np.ndarray,
                  normalisation: str) -> tuple[np.ndarray, np.ndarray]:
    """(sigma, zeta): eq. (13) and the exact time derivative of its second term."""
    if normalisation == "vector":
        n = float(e @ e) + 1.0
        s = e / np.sqrt(n)
        ds = e_dot / np.sqrt(n) - e * float(e @ e_dot) / n ** 1.5
    else:
        n = e * e + 1.0
        s = e / np.sqrt(n)
        ds = e_dot / n ** 1.5
    return e_dot + lam * s, lam * ds


@dataclass
class _ObserverState:
    mu: np.ndarray = field(default_factory=lambda: np.zeros(4))
    u_lagged: np.ndarray | None = None  # estimate of the u the rotors produce
    d_filtered: np.ndarray | None = None  # the low-passed d_hat the control law uses


def model_terms(state: AltAttState, vehicle: VehicleParams, attitude_model: str
                ) -> tuple[np.ndarray, np.ndarray]:
    """(f, B) of eq. (4) with B as a 4x4 matrix (diagonal for the paper's model)."""
    if attitude_model == "paper":
        return model_f(state.xi_dot, vehicle), np.diag(model_b(state.xi, vehicle))
    f_att, b_att = rigid_body_attitude_model(state.xi, state.xi_dot, vehicle)
    f = np.concatenate(([model_f(state.xi_dot, vehicle)[0]], f_att))
    b = np.zeros((4, 4))
    b[0, 0] = model_b(state.xi, vehicle)[0]
    b[1:, 1:] = b_att
    return f, b


def _solve_block(b: np.ndarray, rhs: np.ndarray) -> np.ndarray:
    """B^-1 rhs for B = diag(b00, B_att): altitude alone, attitude as a 3x3 block."""
    u = np.empty(4)
    u[0] = rhs[0] / b[0, 0]
    u[1:] = np.linalg.solve(b[1:, 1:], rhs[1:])
    return u


class DobController:
    """Eq. (13)-(18) at a fixed rate. ``update`` takes one control step."""

    def __init__(self, vehicle: VehicleParams, gains: DobGains):
        self.vehicle = vehicle
        self.dt_s = 1.0 / gains.rate_hz
        self.mixer = Mixer(vehicle)
        self._obs = _ObserverState()
        self._last = None  # (e, e_dot, d_hat, m, zeta) of the last step, to re-base mu on a gain change
        self._set(gains)

    def _set(self, gains: DobGains) -> None:
        self.gains = gains
        self._lam = np.array(gains.lambda_per_s)
        self._k = np.array(gains.k_per_s)
        self._gamma = np.array(gains.gamma_per_s)
        self._lag_alpha = (1.0 - np.exp(-self.dt_s / gains.actuator_lag_s)
                           if gains.actuator_lag_s > 0 else 1.0)
        # Exact discretisation of 1 / (1 + s / (2 pi f)) for a d_hat held over the step; 1 = off.
        hz = np.array(gains.disturbance_filter_hz)
        self._d_on = hz > 0.0
        self._d_alpha = np.where(self._d_on, 1.0 - np.exp(-2.0 * np.pi * hz * self.dt_s), 1.0)

    def set_gains(self, gains: DobGains) -> None:
        """New Lambda, K, Gamma or actuator lag in flight, keeping the disturbance estimate.

        mu is only the observer's internal coordinate (d_hat = mu + Gamma sigma), and the
        forward-Euler step of eq. (18) is, in d_hat terms,
            d_hat[k+1] = d_hat[k] + Gamma (sigma[k+1] - sigma[k]) - dt Gamma (d_hat[k] + m[k])
        with m = f - xi_sp_ddot + B u + zeta. Swapping the gains alone would step d_hat by
        Delta(Gamma sigma). Instead mu is re-based as if the last step had been taken with the
        new gains (new Gamma, sigma and zeta of the new Lambda) from the same d_hat[k]: the
        estimate stays continuous and from now on moves as the new observer moves. The
        structure (rate, normalisation, attitude model) cannot change: build a new controller.
        """
        old = self.gains
        for name in ("rate_hz", "normalisation", "attitude_model"):
            if getattr(gains, name) != getattr(old, name):
                raise ValueError(f"{name} cannot change in flight ({getattr(old, name)!r} -> "
                                 f"{getattr(gains, name)!r})")
        self._set(gains)
        if self._last is not None:
            e, e_dot, d_hat, m, zeta_old = self._last
            sigma_new, zeta_new = sliding_terms(e, e_dot, self._lam, gains.normalisation)
            m_new = m - zeta_old + zeta_new
            self._obs.mu = d_hat - self._gamma * sigma_new - self.dt_s * self._gamma * (d_hat + m_new)

    def reset(self) -> None:
        """Forget the disturbance estimate (e.g. while disarmed on the ground)."""
        self._obs = _ObserverState()
        self._last = None

    def update(self, state: AltAttState, ref: Reference) -> ControlOutput:
        e = tracking_error(state.xi, ref.xi)
        e_dot = state.xi_dot - ref.xi_dot
        sigma, zeta = sliding_terms(e, e_dot, self._lam, self.gains.normalisation)
        f, b = model_terms(state, self.vehicle, self.gains.attitude_model)
        d_hat = self._obs.mu + self._gamma * sigma
        obs = self._obs
        # What the control law cancels: d_hat low-passed per channel (disturbance_filter_hz; the
        # module docstring). The observer below still integrates the unfiltered eq. (18).
        if obs.d_filtered is None:
            obs.d_filtered = d_hat.copy()
        else:
            # (an unfiltered channel takes d_hat itself, bit for bit)
            obs.d_filtered = np.where(self._d_on, obs.d_filtered + self._d_alpha * (d_hat - obs.d_filtered),
                                      d_hat)
        u_req = _solve_block(b, -self._k * sigma - zeta - f + ref.xi_ddot - obs.d_filtered)
        alloc = self.mixer.allocate(u_req)
        # What the rotors produce during this step: the achieved command, or its
        # first-order lag when the observer models the actuator.
        if obs.u_lagged is None:
            obs.u_lagged = alloc.u_achieved.copy()
        else:
            obs.u_lagged = obs.u_lagged + self._lag_alpha * (alloc.u_achieved - obs.u_lagged)
        # Eq. (18), forward Euler.
        m = f - ref.xi_ddot + b @ obs.u_lagged + zeta
        mu_dot = -self._gamma * obs.mu - self._gamma * (m + self._gamma * sigma)
        obs.mu = obs.mu + self.dt_s * mu_dot
        self._last = (e, e_dot, d_hat, m, zeta)
        return ControlOutput(alloc.u_achieved, u_req, alloc, d_hat, e, obs.d_filtered.copy())
