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
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from dob_controller.core.model import Mixer, VehicleParams, model_b, model_f
from dob_controller.core.rotations import wrap_angle_rad
from dob_controller.core.types import AltAttState, ControlOutput, Reference
from dob_controller.core.validation import ParameterError, require_all_positive, require_positive

NORMALISATIONS = ("per_channel", "vector")


def _four(values) -> tuple:
    return tuple(float(v) for v in values)


@dataclass(frozen=True)
class DobGains:
    """Per-channel gains, order [z, roll, pitch, yaw]. Units 1/s."""

    lambda_per_s: tuple = (1.0, 1.0, 1.0, 1.0)  # Remark 1: 0.8 - 1.2
    k_per_s: tuple = (10.0, 10.0, 10.0, 10.0)  # Remark 1: about 10 x Lambda
    gamma_per_s: tuple = (30.0, 60.0, 60.0, 60.0)  # >> 2 pi for eq. (28)'s 1 Hz terms
    normalisation: str = "per_channel"
    rate_hz: float = 400.0

    def __post_init__(self):
        for name in ("lambda_per_s", "k_per_s", "gamma_per_s"):
            values = _four(getattr(self, name))
            if len(values) != 4:
                raise ParameterError(name, f"needs 4 values [z, roll, pitch, yaw], got {len(values)}")
            object.__setattr__(self, name, values)
            require_all_positive(name, values)
        require_positive("rate_hz", self.rate_hz)
        if self.normalisation not in NORMALISATIONS:
            raise ParameterError("normalisation", f"must be one of {NORMALISATIONS}, got {self.normalisation!r}")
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


class DobController:
    """Eq. (13)-(18) at a fixed rate. ``update`` takes one control step."""

    def __init__(self, vehicle: VehicleParams, gains: DobGains):
        self.vehicle = vehicle
        self.gains = gains
        self.dt_s = 1.0 / gains.rate_hz
        self.mixer = Mixer(vehicle)
        self._lam = np.array(gains.lambda_per_s)
        self._k = np.array(gains.k_per_s)
        self._gamma = np.array(gains.gamma_per_s)
        self._obs = _ObserverState()

    def reset(self) -> None:
        """Forget the disturbance estimate (e.g. while disarmed on the ground)."""
        self._obs = _ObserverState()

    def update(self, state: AltAttState, ref: Reference) -> ControlOutput:
        e = tracking_error(state.xi, ref.xi)
        e_dot = state.xi_dot - ref.xi_dot
        sigma, zeta = sliding_terms(e, e_dot, self._lam, self.gains.normalisation)
        f = model_f(state.xi_dot, self.vehicle)
        b = model_b(state.xi, self.vehicle)
        d_hat = self._obs.mu + self._gamma * sigma
        u_req = (-self._k * sigma - zeta - f + ref.xi_ddot - d_hat) / b
        alloc = self.mixer.allocate(u_req)
        # Eq. (18), forward Euler, with the u the motors can actually produce.
        mu_dot = -self._gamma * self._obs.mu - self._gamma * (
            f - ref.xi_ddot + b * alloc.u_achieved + zeta + self._gamma * sigma)
        self._obs.mu = self._obs.mu + self.dt_s * mu_dot
        return ControlOutput(alloc.u_achieved, u_req, alloc, d_hat, e)
