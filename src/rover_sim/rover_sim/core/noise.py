"""Noise processes shared by the sensor and wind models (seeded, no global RNG)."""

from __future__ import annotations

import math
from collections import deque

import numpy as np


class GaussMarkov:
    """First-order Gauss-Markov process, exact discretisation.

    x_{k+1} = a x_k + std sqrt(1 - a^2) n_k with a = exp(-dt / tau): stationary
    standard deviation ``std``, correlation time ``tau`` (tau <= 0: white noise).
    Starts from a draw of the stationary distribution, so the first sample is
    already as large as any later one (a GPS error does not start at zero).
    """

    def __init__(self, std: float | np.ndarray, time_constant_s: float, dt_s: float,
                 rng: np.random.Generator, dim: int = 1):
        self._std = np.broadcast_to(np.asarray(std, dtype=float), (dim,)).copy()
        self._a = math.exp(-dt_s / time_constant_s) if time_constant_s > 0.0 else 0.0
        self._b = math.sqrt(1.0 - self._a * self._a)
        self._rng = rng
        self._dim = dim
        self.value = self._std * rng.normal(size=dim)

    def step(self) -> np.ndarray:
        self.value = self._a * self.value + self._b * self._std * self._rng.normal(size=self._dim)
        return self.value


class PulledIntegral:
    """A Gauss-Markov rate v and its integral p pulled back to zero: p' = v - p / tau_pull.

    The errors of an aided navigation filter: a coloured velocity error (std,
    ``time_constant_s``) whose integral is the position error, corrected
    towards zero by the position aiding (GPS, lidar) with ``pull_time_constant_s``.
    Exact under a zero-order hold of v over each step: p_{k+1} = a p_k + tau (1 - a) v_k,
    a = exp(-dt / tau_pull). Starts from the joint stationary distribution
    (continuous-time moments: var p = std^2 tau_p^2 tau_v / (tau_v + tau_p),
    cov(p, v) = std^2 tau_p tau_v / (tau_v + tau_p)). ``std`` and
    ``pull_time_constant_s``: one value, or one per axis.
    """

    def __init__(self, std, time_constant_s: float, pull_time_constant_s, dt_s: float,
                 rng: np.random.Generator, dim: int = 1):
        self.rate = GaussMarkov(std, time_constant_s, dt_s, rng, dim)
        std = np.broadcast_to(np.asarray(std, dtype=float), (dim,))
        tau_p = np.broadcast_to(np.asarray(pull_time_constant_s, dtype=float), (dim,))
        self._a = np.exp(-dt_s / tau_p)
        self._b = tau_p * (1.0 - self._a)
        tau_v = max(time_constant_s, 0.0)
        gain = tau_p * tau_v / (tau_v + tau_p)  # E[p | v] = gain v
        cond_std = std * np.sqrt(tau_p ** 3 * tau_v) / (tau_v + tau_p)
        self.value = gain * self.rate.value + cond_std * rng.normal(size=dim)

    def step(self) -> tuple[np.ndarray, np.ndarray]:
        """(p, v) one step on."""
        self.value = self._a * self.value + self._b * self.rate.value
        return self.value, self.rate.step()


class DelayLine:
    """Samples taken at stamp t and delivered at t + latency (a sensor's transport delay)."""

    def __init__(self, latency_ns: int):
        self.latency_ns = int(latency_ns)
        self._queue: deque = deque()

    def push(self, stamp_ns: int, sample) -> None:
        self._queue.append((stamp_ns + self.latency_ns, stamp_ns, sample))

    def pop_due(self, now_ns: int) -> list:
        """Every (stamp_ns, sample) whose delivery time has come, oldest first."""
        out = []
        while self._queue and self._queue[0][0] <= now_ns:
            _, stamp, sample = self._queue.popleft()
            out.append((stamp, sample))
        return out
