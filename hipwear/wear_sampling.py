"""Sampling plans kept per rotation: the cup-head map transfers of a gait cycle without their angles.

The wear maps pass between the grids at every step (model.md 7.2): the cup's wear rate onto the
head nodes (:func:`hipwear.wear.cup_field_on_head`, twice per step and update: the periodic
cycle's maps and the implicit update's) and the head's wear depth onto the cup nodes
(:func:`hipwear.wear.head_depth_on_cup`, once per step and update: the wear gap).  Each sampling
rotates every node's direction, takes two arctangents and finds its cell; only the last step,
the bilinear sum, depends on the field.  The rotations Q(t_k) are the same in every cycle, so the
cells and weights of each rotation are computed once and kept (:class:`SamplingPlans`); a kept
plan gives the same values as the sampler (the same arithmetic: tested bit for bit).

Measured (session 20, Head 28, 65 nodes, a steady 3 kN wear rate): the rate is nonzero at 2397
of the 4225 cup nodes (every node with p > 0), so the sampler's support cone (104 deg) skips
only 3404 of the 8320 head nodes.
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

from ._kernels.wear import cup_sampling_plan, head_sampling_plan
from .errors import InvalidParameterError
from .grid import CupGrid, FloatArray
from .wear import HeadGrid

__all__ = ["SAMPLING_BUDGET_MB", "SamplingPlans"]

# default bound on the kept plans (MB): a 100-step cycle needs 3.4 MB at 33 nodes, 34 MB at 65
# and 133 MB at 129 (both directions)
SAMPLING_BUDGET_MB = 160.0

CupPlan = tuple[np.ndarray, FloatArray, FloatArray]
HeadPlan = tuple[np.ndarray, np.ndarray, FloatArray, FloatArray]


class SamplingPlans:
    """Cells and bilinear weights of the cup-head samplings, per rotation (module docstring).

    Parameters
    ----------
    cup_grid, head_grid : CupGrid, HeadGrid
        The two grids (plans belong to this pair).
    budget_mb : float
        Largest total size of the kept plans (MB); a rotation beyond it gets no plan (None: the
        caller samples directly), so the memory stays bounded for any number of rotations.
    """

    def __init__(self, cup_grid: CupGrid, head_grid: HeadGrid, budget_mb: float = SAMPLING_BUDGET_MB) -> None:
        if not (np.isfinite(budget_mb) and budget_mb >= 0):
            raise InvalidParameterError(f"budget_mb = {budget_mb!r} must be a non-negative number of MB")
        self.cup_grid = cup_grid
        self.head_grid = head_grid
        self.budget_bytes = int(budget_mb * 1e6)
        self.nbytes = 0
        self._cup: dict[bytes, CupPlan] = {}
        self._head: dict[bytes, HeadPlan] = {}

    def __len__(self) -> int:
        return len(self._cup) + len(self._head)

    def _fits(self, size: int) -> bool:
        if self.nbytes + size > self.budget_bytes:
            return False
        self.nbytes += size
        return True

    def cup_plan(self, q: npt.ArrayLike) -> CupPlan | None:
        """Return the plan for a cup field at the head nodes rotated by Q (None beyond the budget)."""
        rot = np.ascontiguousarray(q, dtype=float)
        key = rot.tobytes()
        plan = self._cup.get(key)
        if plan is None:
            cup, head = self.cup_grid, self.head_grid
            n = head.r_hat[0].size
            if rot.shape != (3, 3) or not self._fits(n * 24):
                return None
            index = np.empty(n, dtype=np.int64)
            tt, ss = np.empty(n), np.empty(n)
            n_t, n_p = cup.shape
            cup_sampling_plan(cup.inclination, cup.dtheta, cup.dphi, n_t, n_p, rot, head.r_hat, index, tt, ss)
            plan = self._cup[key] = (index, tt, ss)
        return plan

    def head_plan(self, q: npt.ArrayLike) -> HeadPlan | None:
        """Return the plan for a head field at the cup nodes rotated by Q^T (None beyond the budget)."""
        rot = np.ascontiguousarray(q, dtype=float)
        key = rot.tobytes()
        plan = self._head.get(key)
        if plan is None:
            cup, head = self.cup_grid, self.head_grid
            n = cup.r_hat[0].size
            if rot.shape != (3, 3) or not self._fits(n * 32):
                return None
            lower, upper = np.empty(n, dtype=np.int64), np.empty(n, dtype=np.int64)
            tt, ss = np.empty(n), np.empty(n)
            n_t, m = head.shape
            q_t = np.ascontiguousarray(rot.T)
            head_sampling_plan(head.dtheta, head.dphi, n_t, m, q_t, cup.r_hat, lower, upper, tt, ss)
            plan = self._head[key] = (lower, upper, tt, ss)
        return plan
