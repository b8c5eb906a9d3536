"""Fixed-pattern CSC matrices for persistent sparse solvers.

OSQP and Clarabel update matrix values in place only when the sparsity pattern is
unchanged, so every entry of the (small, dense) step matrices is stored, zeros
included, and updates pass the values in CSC order.
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp


class DensePattern:
    """A full (or upper-triangular) CSC pattern for matrices of one shape."""

    def __init__(self, rows: int, cols: int, upper: bool = False) -> None:
        row_idx, col_idx = [], []
        indptr = [0]
        for j in range(cols):
            rows_j = range(min(j + 1, rows)) if upper else range(rows)
            row_idx.extend(rows_j)
            col_idx.extend([j] * len(rows_j))
            indptr.append(len(row_idx))
        self.shape = (rows, cols)
        self.rows = np.array(row_idx, dtype=np.int64)
        self.cols = np.array(col_idx, dtype=np.int64)
        self.indptr = np.array(indptr, dtype=np.int64)

    def values(self, dense: np.ndarray) -> np.ndarray:
        """The pattern's entries of ``dense`` in CSC order (a new array)."""
        return dense[self.rows, self.cols]

    def matrix(self, dense: np.ndarray) -> sp.csc_matrix:
        """A CSC matrix holding every pattern entry of ``dense``, zeros included."""
        return sp.csc_matrix(
            (self.values(dense), self.rows.copy(), self.indptr.copy()), shape=self.shape
        )
