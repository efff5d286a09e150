"""The trunk solve's normal equations: a banded trunk block bordered by a few footholds, by block elimination.

The Gauss–Newton normal matrix of :mod:`gaitlab.motion.retarget.trunk_solve` is symmetric
positive definite with the structure ``A = [[T, C], [Cᵀ, F]]``: ``T`` over the trunk path, sample
by sample (three unknowns a sample; the smoothness and balance rows reach two samples either
side and each leg's rows stay within a sample, so ``T`` is banded, half-bandwidth ≈ 6), ``F`` over
the window's footholds (tens of unknowns) and ``C`` their coupling (a foothold with the samples
of its stance). A general sparse LU of ``A`` fills in between the footholds' rows; instead,

    T = L Lᵀ (banded Cholesky, LAPACK ``pbtrf``),   [W, w] = L⁻¹ [C, b_T]   (forward substitution, ``tbtrs``),
    (F − Wᵀ W) x_F = b_F − Wᵀ w   (the footholds' Schur complement, dense, small),
    x_T = L⁻ᵀ (w − W x_F)   (one back substitution),

which costs O(n · (band² + band · footholds + footholds²)) and O(n · footholds) memory for n trunk
samples. A foothold's column of ``C`` is zero before its stance, and so is its column of ``W``:
its forward substitution starts there (the trailing block of ``L``), about half the work of a
full ``T⁻¹ C``. The products with ``W`` are NumPy's ``einsum`` (no threaded BLAS product: on a
loaded machine OpenBLAS's threads made ``WᵀW`` of a 12 s window take 0.2–0.7 s instead of 10 ms).
Units: those of the caller's unknowns.
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp
from scipy.linalg import solve
from scipy.linalg.lapack import dpbtrf, dpbtrs, dtbtrs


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
        """``x`` with ``A x = b`` (module docstring)."""
        n_trunk = self.band.shape[1]
        factor, info = dpbtrf(self.band, lower=1)
        if info != 0:
            raise ArithmeticError(f"trunk solve: normal matrix not positive definite (LAPACK pbtrf info {info})")
        if self.coupling.shape[1] == 0:
            return dpbtrs(factor, b, lower=1)[0]
        coupling = self.coupling.tocsc()
        coupling.sort_indices()
        n_feet = coupling.shape[1]
        w = np.zeros((n_trunk, n_feet + 1), order="F")  # [W, w_b] = L⁻¹ [C, b_T], in place
        coupling.toarray(out=w[:, :-1])
        w[:, -1] = b[:n_trunk]
        counts = np.diff(coupling.indptr)
        first = np.where(counts > 0, coupling.indices[np.minimum(coupling.indptr[:-1], max(coupling.nnz - 1, 0))],
                         n_trunk)
        for j, start in enumerate(np.append(first, 0)):  # a foothold's column is 0 before its first sample
            if start < n_trunk:
                w[start:, j:j + 1] = dtbtrs(factor[:, start:], w[start:, j:j + 1], uplo="L")[0]
        w_c, w_b = w[:, :-1], w[:, -1]
        schur = self.feet - np.einsum("ri,rj->ij", w_c, w_c)  # einsum: no threaded BLAS
        feet = solve(schur, b[n_trunk:] - np.einsum("ri,r->i", w_c, w_b), assume_a="pos")
        trunk = dtbtrs(factor, (w_b - np.einsum("ri,i->r", w_c, feet))[:, None], uplo="L", trans="T")[0][:, 0]
        return np.concatenate([trunk, feet])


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
