"""The trunk solve's normal equations: a banded trunk block bordered by a few footholds, by block elimination.

The Gauss–Newton normal matrix of :mod:`gaitlab.motion.retarget.trunk_solve` is symmetric
positive definite with the structure ``A = [[T, C], [Cᵀ, F]]``: ``T`` over the trunk path, sample
by sample (three unknowns a sample; the smoothness and balance rows reach two samples either
side and each leg's rows stay within a sample, so ``T`` is banded, half-bandwidth ≈ 6), ``F`` over
the window's footholds (tens of unknowns) and ``C`` their coupling (a foothold with the samples
of its stance). A general sparse LU of ``A`` fills in between the footholds' rows; instead,

    T = L Lᵀ (banded Cholesky, LAPACK ``pbtrf``),   [Z, y] = T⁻¹ [C, b_T]   (one ``pbtrs``),
    (F − Cᵀ Z) x_F = b_F − Cᵀ y   (the footholds' Schur complement, dense, small),
    x_T = y − Z x_F,

which costs O(n · (band² + band · footholds)) and O(n · footholds) memory for n trunk samples.
The products with ``C`` are sparse (each foothold meets only its stance's samples) and nothing
goes through a threaded BLAS product: on a loaded machine OpenBLAS's threads made ``WᵀW`` of a
12 s window take 0.2–0.7 s instead of 10 ms.
Units: those of the caller's unknowns.
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp
from scipy.linalg import solve
from scipy.linalg.lapack import dpbtrf, dpbtrs


class NormalMatrix:
    """``[[T, C], [Cᵀ, F]]`` (module docstring), stored as ``T``'s lower band (LAPACK's layout:
    ``band[k, j] = T[j + k, j]``), ``C`` sparse and ``F`` dense; the trunk solve adds its legs'
    blocks to them."""

    def __init__(self, band: np.ndarray, coupling: sp.csr_matrix, feet: np.ndarray):
        self.band, self.coupling, self.feet = band, coupling, feet

    @classmethod
    def from_sparse(cls, a: sp.csr_matrix, n_trunk: int, min_bandwidth: int = 2) -> "NormalMatrix":
        """From sparse ``a``, its first ``n_trunk`` unknowns the banded block (at least ``min_bandwidth`` wide)."""
        t = a[:n_trunk, :n_trunk].tocoo()
        lower = t.row >= t.col
        offsets = (t.row - t.col)[lower]
        band = np.zeros((max(int(offsets.max(initial=0)), min_bandwidth) + 1, n_trunk))
        np.add.at(band, (offsets, t.col[lower]), t.data[lower])
        return cls(band, a[:n_trunk, n_trunk:].tocsr(), a[n_trunk:, n_trunk:].toarray())

    def copy(self) -> "NormalMatrix":
        """A copy to add to (the coupling shared: it is replaced, never changed in place)."""
        return NormalMatrix(self.band.copy(), self.coupling, self.feet.copy())

    def solve(self, b: np.ndarray) -> np.ndarray:
        """``x`` with ``A x = b``."""
        n_trunk = self.band.shape[1]
        factor, info = dpbtrf(self.band, lower=1)
        if info != 0:
            raise ArithmeticError(f"trunk solve: normal matrix not positive definite (LAPACK pbtrf info {info})")

        def trunk_solve(rhs, overwrite=False):
            x, _ = dpbtrs(factor, rhs, lower=1, overwrite_b=overwrite)
            return x

        if self.coupling.shape[1] == 0:
            return trunk_solve(b)
        coupling_t = self.coupling.T.tocsr()
        # one banded solve for Z = T⁻¹ C and y = T⁻¹ b_T together; then x_T = y − Z x_F
        rhs = np.zeros((n_trunk, self.coupling.shape[1] + 1), order="F")
        self.coupling.toarray(out=rhs[:, :-1])
        rhs[:, -1] = b[:n_trunk]
        zy = trunk_solve(rhs, overwrite=True)  # in place: a (trunk × footholds) array fewer
        z, y = zy[:, :-1], zy[:, -1]
        schur = self.feet - coupling_t @ z
        feet = solve(schur, b[n_trunk:] - coupling_t @ y, assume_a="pos")
        return np.concatenate([y - np.einsum("ij,j->i", z, feet), feet])  # einsum: no threaded BLAS


class CouplingPattern:
    """``C``'s sparsity, the given entries' and those at ``(rows, cols)`` (the trunk solve's legs' blocks), built
    once: :meth:`with_values` writes values there each iteration (no sparse sum, no re-sorting)."""

    def __init__(self, base: sp.csr_matrix, rows: np.ndarray, cols: np.ndarray):
        shape = base.shape
        base = base.tocoo()
        pattern = sp.csr_matrix((np.ones(len(base.row) + len(rows)), (np.concatenate([base.row, rows]),
                                                                      np.concatenate([base.col, cols]))), shape=shape)
        pattern.sum_duplicates()
        pattern.sort_indices()
        keys = np.repeat(np.arange(shape[0]), np.diff(pattern.indptr)) * shape[1] + pattern.indices
        self.shape, self.indices, self.indptr = shape, pattern.indices, pattern.indptr
        self.base_data = np.zeros(len(keys))
        np.add.at(self.base_data, np.searchsorted(keys, base.row * shape[1] + base.col), base.data)
        self.position = np.searchsorted(keys, np.asarray(rows) * shape[1] + np.asarray(cols))

    def with_values(self, values: list) -> sp.csr_matrix:
        """``C`` plus ``values`` (arrays whose elements, raveled and concatenated, are those at ``(rows, cols)``)."""
        data = self.base_data.copy()
        if values:
            data += np.bincount(self.position, np.concatenate([v.ravel() for v in values]), minlength=len(data))
        return sp.csr_matrix((data, self.indices, self.indptr), shape=self.shape)


__all__ = ["CouplingPattern", "NormalMatrix"]
