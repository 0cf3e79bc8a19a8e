"""Setpoint reference filter: smooth xi_sp, xi_sp_dot, xi_sp_ddot from stepwise setpoints.

Each channel is a critically damped third-order linear filter
    r''' = w^3 (x - r) - 3 w^2 r' - 3 w r''
(triple pole at -w), discretised exactly for a setpoint held over each step
(zero-order hold), so the output is the same at any rate and the
acceleration r'' is continuous: a setpoint step never puts a step into u.
Its low-frequency lag is 3 / w seconds. The yaw channel filters the wrapped
error, so a setpoint jump from +179 deg to -179 deg turns 2 deg, not 358.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from precland_common.core.rotations import wrap_angle_rad
from precland_common.core.validation import ParameterError, require_all_positive, require_positive

from dob_controller.core.types import Reference


def expm(a: np.ndarray) -> np.ndarray:
    """Matrix exponential by scaling and squaring with a Taylor series (small matrices)."""
    norm = np.linalg.norm(a, ord=np.inf)
    squarings = max(0, int(np.ceil(np.log2(norm))) + 1) if norm > 0.5 else 0
    scaled = a / (2 ** squarings)
    result = np.eye(a.shape[0])
    term = np.eye(a.shape[0])
    for k in range(1, 20):
        term = term @ scaled / k
        result = result + term
    for _ in range(squarings):
        result = result @ result
    return result


@dataclass(frozen=True)
class ReferenceFilterParams:
    # [z, roll, pitch, yaw]; z tuned with the planner's descent (4.0 before: 0.75 s of lag on a ramp)
    bandwidth_radps: tuple = (4.8, 40.0, 40.0, 20.0)
    rate_hz: float = 400.0

    def __post_init__(self):
        values = tuple(float(v) for v in self.bandwidth_radps)
        if len(values) != 4:
            raise ParameterError("bandwidth_radps", "needs 4 values [z, roll, pitch, yaw]")
        object.__setattr__(self, "bandwidth_radps", values)
        require_all_positive("bandwidth_radps", values)
        require_positive("rate_hz", self.rate_hz)
        for i, w in enumerate(values):
            # A discrete filter cannot follow more than the Nyquist rate: w dt <= pi.
            if w / self.rate_hz > np.pi:
                raise ParameterError(f"bandwidth_radps[{i}]", f"w / rate_hz = {w / self.rate_hz:.3f} > pi: "
                                     f"beyond what {self.rate_hz} Hz can represent")


class ReferenceFilter:
    def __init__(self, params: ReferenceFilterParams):
        self._state = None  # 4 x 3: [r, r', r''] per channel
        self.set_params(params)

    def set_params(self, params: ReferenceFilterParams) -> None:
        """New bandwidths; the reference [r, r', r''] is kept, so nothing jumps."""
        dt = 1.0 / params.rate_hz
        phi, gam = [], []  # per channel: 3x3 state transition and 3-vector input gain
        for w in params.bandwidth_radps:
            a = np.array([[0.0, 1.0, 0.0], [0.0, 0.0, 1.0], [-w ** 3, -3 * w ** 2, -3 * w]])
            b = np.array([0.0, 0.0, w ** 3])
            # Exact ZOH discretisation via the augmented exponential.
            aug = np.zeros((4, 4))
            aug[:3, :3] = a * dt
            aug[:3, 3] = b * dt
            e = expm(aug)
            phi.append(e[:3, :3])
            gam.append(e[:3, 3])
        if not all(np.all(np.isfinite(m)) for m in (*phi, *gam)):
            raise ValueError(f"bandwidths {params.bandwidth_radps} give a non-finite filter")
        # Assigned only once all of it is computed: a refused change leaves the filter as it was.
        self.params, self._phi, self._gam = params, phi, gam

    def reset(self, xi=None) -> None:
        """Restart at rest at ``xi`` (or at the next setpoint when None)."""
        self._state = None if xi is None else np.column_stack(
            (np.asarray(xi, dtype=float), np.zeros(4), np.zeros(4)))

    @property
    def initialised(self) -> bool:
        return self._state is not None

    def current(self) -> Reference:
        s = self._state
        return Reference(s[:, 0].copy(), s[:, 1].copy(), s[:, 2].copy())

    def update(self, xi_sp) -> Reference:
        """Advance one step towards setpoint ``xi_sp``; returns the reference after the step."""
        xi_sp = np.asarray(xi_sp, dtype=float)
        if self._state is None:
            self.reset(xi_sp)
            return self.current()
        target = xi_sp.copy()
        target[3] = self._state[3, 0] + wrap_angle_rad(xi_sp[3] - self._state[3, 0])
        for i in range(4):
            self._state[i] = self._phi[i] @ self._state[i] + self._gam[i] * target[i]
        self._state[3, 0] = wrap_angle_rad(self._state[3, 0])
        return self.current()
