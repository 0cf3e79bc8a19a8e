"""External disturbances: eq. (28) of the paper (and, later, wind).

Eq. (28) is applied as the paper applies it: accelerations added to the
altitude channel (m/s^2, world z) and to the three attitude channels
(rad/s^2; in the rigid body we add them to the body angular acceleration,
which equals the Euler-angle acceleration near level flight).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from dob_controller.core.validation import require_non_negative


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
