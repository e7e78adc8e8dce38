"""The residual-and-Jacobian protocol that is all a continuer ever sees.

A continuation problem is a smooth map :math:`R(u, \\lambda) = 0` with
:math:`u \\in \\mathbb{R}^n`, one scalar parameter :math:`\\lambda` and ``n`` equations.
``continuation`` depends on this protocol only, never on mechanics.
"""

from __future__ import annotations

from typing import Protocol, runtime_checkable

import numpy as np

Matrix = "np.ndarray | scipy.sparse.spmatrix | scipy.sparse.sparray"


@runtime_checkable
class ContinuationProblem(Protocol):
    """Structural interface of a problem that can be continued.

    Implementers provide

    1. ``size`` -- the number of unknowns ``n`` (and equations);
    2. ``residual(u, lam)`` -- the residual vector, shape ``(n,)``;
    3. ``jacobian(u, lam)`` -- a pair ``(dR/du, dR/dlam)``; ``dR/du`` is dense
       ``(n, n)`` or scipy sparse, ``dR/dlam`` has shape ``(n,)``;
    4. ``scale(u)`` -- positive weights ``(n,)`` that make the unknowns comparable
       in the arclength norm (return ones when nothing better is known).

    Optional: ``factor_blocks`` -- index blocks of unknowns on which ``dR/du`` is block
    diagonal, passed to :class:`~contband._core.linalg.Factorization` (exact block
    elimination, e.g. of a linear fluid per harmonic); absent or None for a plain LU.
    ``factor_pencils`` -- with ``factor_blocks``: per block a
    :class:`~contband._core.pencil.SymmetricPencil` :math:`(K, M)` or None; a block whose
    values are :math:`K - sM` is then solved through the pencil's eigenvectors.
    ``lam_bounds`` -- ``(lo, hi)``, the closed interval of ``lam`` where the problem can be
    evaluated; continuers stay inside and end a branch on its bound (``LEFT_DOMAIN``).
    ``factor_order`` -- an ordering of the unknowns in which a sparse ``dR/du`` is banded
    (the LU then follows it instead of a generic fill-reducing ordering); absent or None.
    ``factor_levels`` -- with ``factor_order``: the number of unknowns in each consecutive
    level of that order on which ``dR/du`` is block tridiagonal (each level coupled only to
    its neighbours; the unknowns after the last level couple to everything); the LU is then
    computed level by level (:class:`~contband._core.banded.BlockTridiagonalLU`).
    """

    @property
    def size(self) -> int:
        """Number of unknowns, equal to the number of equations."""
        ...

    def residual(self, u: np.ndarray, lam: float) -> np.ndarray:
        """Residual :math:`R(u, \\lambda)`."""
        ...

    def jacobian(self, u: np.ndarray, lam: float) -> tuple[object, np.ndarray]:
        """Partial derivatives :math:`(\\partial R/\\partial u, \\partial R/\\partial\\lambda)`."""
        ...

    def scale(self, u: np.ndarray) -> np.ndarray:
        """Weights of the unknowns in the arclength norm."""
        ...
