"""Newmark time integration of eq. (14) with Newton–Raphson on the contact (eqs 15–17).

The linear part of the effective matrix of eq. (17), [A₀] = M/(βΔt²) + γC/(βΔt) + K, is
constant: it is factorised once (banded Cholesky). The nonlinear contact force acts on a small
set S of DOFs (the mass in contact, the wheel's rotation and the rail nodes under the contact
line), so each Newton–Raphson iteration of eq. (17),

    [A₀ − K_T − γ/(βΔt)·C_T] Δq = −P,

is solved exactly through the Schur complement on S: with q* = A₀⁻¹·b (the step without contact)
and G = (A₀⁻¹)_SS, the unknowns on S satisfy q_S = q*_S + G·F_S(q_S), and the whole state
follows as q = q* + A₀⁻¹[:, S]·F_S. This is the same Newton iteration as on the full system.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp
from numpy.typing import NDArray
from scipy.linalg import cho_solve_banded, cholesky_banded

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]


@dataclass(frozen=True)
class NewmarkCoefficients:
    """Newmark-β constants for step Δt (β = 1/4, γ = 1/2: the average-acceleration rule)."""

    dt: float
    beta: float = 0.25
    gamma: float = 0.5

    @property
    def a0(self) -> float:
        return 1.0 / (self.beta * self.dt**2)

    @property
    def a1(self) -> float:
        """∂q̇_{n+1}/∂q_{n+1} = γ/(βΔt)."""
        return self.gamma / (self.beta * self.dt)

    @property
    def a2(self) -> float:
        return 1.0 / (self.beta * self.dt)

    @property
    def a3(self) -> float:
        return 1.0 / (2.0 * self.beta) - 1.0

    @property
    def a4(self) -> float:
        return self.gamma / self.beta - 1.0

    @property
    def a5(self) -> float:
        return self.dt * (self.gamma / (2.0 * self.beta) - 1.0)

    def effective_matrix(
        self, mass: sp.spmatrix, damping: sp.spmatrix, stiffness: sp.spmatrix
    ) -> sp.csr_matrix:
        """[A₀] = a0·M + a1·C + K."""
        return (self.a0 * mass + self.a1 * damping + stiffness).tocsr()

    def velocity(
        self, q_new: FloatArray, q: FloatArray, v: FloatArray, a: FloatArray
    ) -> FloatArray:
        """q̇_{n+1} from q_{n+1} and the state at n."""
        return self.a1 * (q_new - q) - self.a4 * v - self.a5 * a

    def acceleration(
        self, q_new: FloatArray, q: FloatArray, v: FloatArray, a: FloatArray
    ) -> FloatArray:
        """q̈_{n+1} from q_{n+1} and the state at n."""
        return self.a0 * (q_new - q) - self.a2 * v - self.a3 * a


class BandedCholesky:
    """A symmetric positive definite sparse matrix, factorised once in banded form."""

    def __init__(self, matrix: sp.spmatrix) -> None:
        coo = sp.triu(matrix).tocoo()
        n = matrix.shape[0]
        self.n = n
        self.bandwidth = int((coo.col - coo.row).max()) if coo.nnz else 0
        ab = np.zeros((self.bandwidth + 1, n))
        ab[self.bandwidth + coo.row - coo.col, coo.col] = coo.data
        self._factor = cholesky_banded(ab, lower=False, check_finite=False)
        self._columns = np.zeros((n, 0))
        self._column_of: dict[int, int] = {}

    def solve(self, rhs: FloatArray) -> FloatArray:
        """A⁻¹·rhs (rhs may have several columns)."""
        return cho_solve_banded((self._factor, False), rhs, check_finite=False)

    def inverse_columns(self, dofs: IntArray) -> FloatArray:
        """Columns A⁻¹[:, dofs], computed once per DOF and cached."""
        missing = [int(d) for d in dofs if int(d) not in self._column_of]
        if missing:
            start = len(self._column_of)
            if start + len(missing) > self._columns.shape[1]:
                grown = np.zeros(
                    (self.n, max(2 * self._columns.shape[1], start + len(missing), 64))
                )
                grown[:, :start] = self._columns[:, :start]
                self._columns = grown
            unit = np.zeros((self.n, len(missing)))
            unit[missing, np.arange(len(missing))] = 1.0
            self._columns[:, start : start + len(missing)] = self.solve(unit)
            for i, d in enumerate(missing):
                self._column_of[d] = start + i
        return self._columns[:, [self._column_of[int(d)] for d in dofs]]
