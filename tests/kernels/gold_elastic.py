"""Plain NumPy twin of :mod:`hipwear._kernels.elastic`: the dense influence block by fancy indexing.

D[rows, cols][a, b] = infl[i_a - i_b + n - 1, j_a - j_b + n - 1] for flat node indices
rows[a] = i_a n + j_a and cols[b] = i_b n + j_b of an n x n grid (model.md 6.1: the deformation at
node a per unit pressure at node b depends only on their offset).
"""

from __future__ import annotations

import numpy as np


def gather_influence_gold(infl: np.ndarray, n: int, rows: np.ndarray, cols: np.ndarray) -> np.ndarray:
    """Return the dense block D[rows, cols] of the convolution with the cell kernel ``infl``."""
    ri, rj = np.divmod(np.asarray(rows), n)
    ci, cj = np.divmod(np.asarray(cols), n)
    return infl[ri[:, None] - ci[None, :] + n - 1, rj[:, None] - cj[None, :] + n - 1]
