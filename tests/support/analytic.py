"""A labeller with a closed-form answer, to test the labelling machinery without physics
(a test helper, not part of the package).

A release succeeds iff its centre is within ``half_width`` of the origin in x
and y (with ``rate`` below 1: with that probability there, a plateau whose best
achievable threshold is known); the object stays exactly where it was released. It obeys the labeller
contract (picklable, top level, ``RESULT_SCHEMA`` rows for ``task.states()``),
so executors, the store and resuming can be exercised in milliseconds.
"""
from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np
import pyarrow as pa

from sbaes.errors import SbaesValueError
from sbaes.sampling.sampler import ChunkTask
from sbaes.sampling.schema import result_table


@dataclass(frozen=True, slots=True)
class AnalyticConfig:
    """Settings of ``analytic_labeller`` (passed as ``task.config``).

    ``delay`` seconds are slept per chunk, to imitate a slow simulation;
    releases above ``timeout_z`` are reported as timed out (and failed).
    """

    half_width: float = 0.3
    delay: float = 0.0
    timeout_z: float | None = None
    rate: float = 1.0

    def __post_init__(self) -> None:
        if not self.half_width > 0:
            raise SbaesValueError(f"The 'half_width' parameter of AnalyticConfig must be > 0. "
                                  f"Got {self.half_width!r} instead.")
        if not 0 < self.rate <= 1:
            raise SbaesValueError(f"The 'rate' parameter of AnalyticConfig must be in (0, 1]. "
                                  f"Got {self.rate!r} instead.")
        if not self.delay >= 0:
            raise SbaesValueError(f"The 'delay' parameter of AnalyticConfig must be >= 0. "
                                  f"Got {self.delay!r} instead.")


def quaternion_from_euler(roll: np.ndarray, pitch: np.ndarray, yaw: np.ndarray) -> np.ndarray:
    """(n, 4) quaternions ``qx qy qz qw``, the convention of ``pybullet.getQuaternionFromEuler``."""
    cr, sr = np.cos(roll / 2), np.sin(roll / 2)
    cp, sp = np.cos(pitch / 2), np.sin(pitch / 2)
    cy, sy = np.cos(yaw / 2), np.sin(yaw / 2)
    return np.stack([sr * cp * cy - cr * sp * sy,
                     cr * sp * cy + sr * cp * sy,
                     cr * cp * sy - sr * sp * cy,
                     cr * cp * cy + sr * sp * sy], axis=1)


def analytic_labeller(task: ChunkTask) -> pa.Table:
    """Label a chunk by the box rule of ``task.config`` (an ``AnalyticConfig``, or None for defaults)."""
    config = task.config if task.config is not None else AnalyticConfig()
    if not isinstance(config, AnalyticConfig):
        raise SbaesValueError(f"analytic_labeller needs an AnalyticConfig as task.config. "
                              f"Got {type(config).__name__} instead.")
    if config.delay:
        time.sleep(config.delay)
    states = task.states()
    x, y, z = states[:, 0], states[:, 1], states[:, 2]
    success = (np.abs(x) < config.half_width) & (np.abs(y) < config.half_width)
    if config.rate < 1:
        # A draw per release, fixed by the chunk, so a rerun labels the same.
        rng = np.random.default_rng([task.seed, task.size_index, task.chunk_index, task.start_id])
        success &= rng.random(task.count) < config.rate
    status = np.full(task.count, "ok", dtype=object)
    if config.timeout_z is not None:
        timed_out = z > config.timeout_z
        status[timed_out] = "timeout"
        success &= ~timed_out
    final_pose = np.concatenate([states[:, :3], quaternion_from_euler(*states[:, 3:].T)], axis=1)
    return result_table(task, states, np.where(success, 1, -1), final_pose,
                        np.zeros(task.count, dtype=np.float32), status)
