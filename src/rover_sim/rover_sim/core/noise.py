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
