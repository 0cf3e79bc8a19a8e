"""External disturbances: eq. (28) of the paper, and wind with turbulence and gusts.

Eq. (28) is applied as the paper applies it: accelerations added to the
altitude channel (m/s^2, world z) and to the three attitude channels
(rad/s^2; in the rigid body we add them to the body angular acceleration,
which equals the Euler-angle acceleration near level flight).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from precland_common.core.validation import require_finite, require_non_negative, require_positive

from rover_sim.core.noise import GaussMarkov


@dataclass(frozen=True)
class PaperDisturbanceParams:
    enabled: bool = True
    # White-noise part w_d of eq. (28): standard deviation of each element per
    # control step; the paper does not state it.
    noise_std_z_mps2: float = 0.05
    noise_std_att_radps2: float = 0.02

    def __post_init__(self):
        require_non_negative("noise_std_z_mps2", self.noise_std_z_mps2)
        require_non_negative("noise_std_att_radps2", self.noise_std_att_radps2)


def paper_disturbance_deterministic(t_s: float) -> np.ndarray:
    """The sinusoidal part of eq. (28): [d1 m/s^2, d2, d3, d4 rad/s^2]."""
    return np.array([
        0.5 * np.sin(0.8 * np.pi * t_s),
        0.2 * np.sin(2.0 * np.pi * t_s),
        0.2 * np.sin(2.0 * np.pi * t_s + np.pi / 3.0),
        0.2 * np.sin(2.0 * np.pi * t_s - np.pi / 12.0),
    ])


def paper_disturbance(t_s: float, params: PaperDisturbanceParams, rng: np.random.Generator) -> np.ndarray:
    """Eq. (28) with its white-noise term drawn from ``rng``."""
    if not params.enabled:
        return np.zeros(4)
    noise = rng.normal(0.0, 1.0, 4) * np.array(
        [params.noise_std_z_mps2] + [params.noise_std_att_radps2] * 3)
    return paper_disturbance_deterministic(t_s) + noise


@dataclass(frozen=True)
class WindParams:
    """Wind: a mean, first-order Gauss-Markov turbulence, and discrete (1 - cos) gusts.

    Turbulence per axis follows w_dot = -w / tau + sigma sqrt(2 / tau) n(t)
    (stationary standard deviation sigma, correlation time tau), a first-order
    stand-in for the Dryden spectrum at low altitude. Gusts start as a Poisson
    process (``gust_rate_per_s``) in a random horizontal direction with a
    (1 - cos) profile of ``gust_duration_s`` and peak ``gust_peak_mps``, the
    discrete-gust shape of MIL-F-8785C.
    """

    enabled: bool = False
    mean_speed_mps: float = 0.0
    mean_direction_deg: float = 0.0  # direction the wind blows towards, from east, CCW
    turbulence_std_mps: float = 0.5
    turbulence_time_constant_s: float = 2.0
    gust_rate_per_s: float = 0.05
    gust_peak_mps: float = 2.0
    gust_duration_s: float = 2.0

    def __post_init__(self):
        for name in ("mean_speed_mps", "turbulence_std_mps", "gust_rate_per_s", "gust_peak_mps"):
            require_non_negative(name, getattr(self, name))
        require_positive("turbulence_time_constant_s", self.turbulence_time_constant_s)
        require_positive("gust_duration_s", self.gust_duration_s)
        require_finite("mean_direction_deg", self.mean_direction_deg)


class WindModel:
    """``sample(t, dt)`` -> wind velocity (world ENU, m/s) at time t; call with increasing t."""

    def __init__(self, params: WindParams, rng: np.random.Generator):
        self.params = params
        self._rng = rng
        d = np.radians(params.mean_direction_deg)
        self._mean = params.mean_speed_mps * np.array([np.cos(d), np.sin(d), 0.0])
        self._turb: GaussMarkov | None = None
        self._gust_start_s = -np.inf
        self._gust_dir = np.zeros(3)

    def sample(self, t_s: float, dt_s: float) -> np.ndarray:
        p = self.params
        if not p.enabled:
            return np.zeros(3)
        if self._turb is None:
            self._turb = GaussMarkov(p.turbulence_std_mps, p.turbulence_time_constant_s, dt_s, self._rng, 3)
        turb = self._turb.step()
        if t_s - self._gust_start_s > p.gust_duration_s and self._rng.random() < p.gust_rate_per_s * dt_s:
            self._gust_start_s = t_s
            ang = self._rng.uniform(0.0, 2.0 * np.pi)
            self._gust_dir = np.array([np.cos(ang), np.sin(ang), 0.0])
        gust = np.zeros(3)
        tau = t_s - self._gust_start_s
        if 0.0 <= tau <= p.gust_duration_s:
            shape = 0.5 * (1.0 - np.cos(2.0 * np.pi * tau / p.gust_duration_s))
            gust = self._gust_dir * p.gust_peak_mps * shape
        return self._mean + turb + gust
