"""Synthetic ground truth for tests and benchmarks (no simulator needed).

A die-on-table stand-in: x, y uniform in [-0.4, 0.4], success iff
|x| < 0.3 and |y| < 0.3; with ``coupling`` the release must also be low
(z below the middle of its range) near the edge (max(|x|, |y|) > 0.2), the
dependence the paper says N-Bins cannot express.  Orientation parameters are
irrelevant.  Labels are flipped with probability ``noise``.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from sbaes.model.constants import PARAMETERS

LIMITS = {"x": (-0.4, 0.4), "y": (-0.4, 0.4), "z": (0.75, 1.2),
          "roll": (-np.pi, np.pi), "pitch": (-np.pi, np.pi), "yaw": (-np.pi, np.pi)}


@dataclass(frozen=True, slots=True)
class SyntheticTask:
    """Ground-truth success rule over named parameters."""

    parameters: tuple[str, ...] = PARAMETERS
    coupling: bool = False
    noise: float = 0.05
    half_width: float = 0.3
    inner: float = 0.2

    @property
    def limits(self) -> dict[str, tuple[float, float]]:
        return {p: LIMITS[p] for p in self.parameters}

    def truth(self, X: np.ndarray) -> np.ndarray:
        """Noise-free success (bool) of each state."""
        col = {p: X[:, j] for j, p in enumerate(self.parameters)}
        r = np.maximum(np.abs(col["x"]), np.abs(col["y"]))
        ok = r < self.half_width
        if self.coupling:
            zlo, zhi = LIMITS["z"]
            ok &= (r < self.inner) | (col["z"] < 0.5 * (zlo + zhi))
        return ok

    def true_fraction(self) -> float:
        """Share of the sampling box that is truly safe."""
        span = LIMITS["x"][1] - LIMITS["x"][0]
        full = (2 * self.half_width / span) ** 2
        if not self.coupling:
            return full
        inner = (2 * self.inner / span) ** 2
        return inner + 0.5 * (full - inner)

    def label(self, X: np.ndarray, rng: np.random.Generator) -> np.ndarray:
        """Noisy labels in {-1, +1} (a stand-in for simulating)."""
        ok = self.truth(X) ^ (rng.random(X.shape[0]) < self.noise)
        return np.where(ok, 1, -1)

    def draw(self, m: int, rng: np.random.Generator) -> np.ndarray:
        lim = self.limits
        lo = np.array([lim[p][0] for p in self.parameters])
        hi = np.array([lim[p][1] for p in self.parameters])
        return lo + rng.random((m, len(self.parameters))) * (hi - lo)

    def sample(self, m: int, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
        """``m`` uniform states and their noisy labels."""
        X = self.draw(m, rng)
        return X, self.label(X, rng)

