"""Linear solves shared by the correctors: dense or sparse LU with the sign of the determinant.

The factorizations (plain, by levels, by block elimination, with a replaced last row);
the bordered matrices they solve are built in :mod:`contband._core.bordered`, the checked
symmetric solves are in :mod:`contband._core.symmetric`.
"""

from __future__ import annotations

import logging

import numpy as np
import scipy.linalg as sla
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from contband._core.banded import BlockTridiagonalLU, block_cost, merge_levels

# the bordered matrices and the checked symmetric solves were defined here: their old path
from contband._core.bordered import (  # noqa: F401
    RowUpdate,
    _BorderedPattern,
    append_borders,
    bordered,
    zero_slot,
)
from contband._core.errors import SingularJacobianError
from contband._core.pencil import ModalBlocks, PencilSolver
from contband._core.schur import SchurPattern, block_matrix
from contband._core.symmetric import BACKWARD_TOL, backward_error, solve_symmetric  # noqa: F401

log = logging.getLogger("contband")

_GETRF, _GETRS = sla.get_lapack_funcs(("getrf", "getrs"), dtype=np.float64)


def _permutation_parity(perm: np.ndarray) -> int:
    """+1 for an even permutation, -1 for an odd one (cycle count)."""
    perm = np.asarray(perm)
    seen = np.zeros(perm.size, dtype=bool)
    cycles = 0
    for i in range(perm.size):
        if not seen[i]:
            cycles += 1
            j = i
            while not seen[j]:
                seen[j] = True
                j = perm[j]
    return 1 if (perm.size - cycles) % 2 == 0 else -1


class Factorization:
    """LU factorization of a square matrix (dense LAPACK, level blocks or sparse SuperLU).

    Parameters
    ----------
    a
        Dense array or scipy sparse matrix.
    blocks
        Optional, sparse only: index blocks on which ``a`` is block diagonal (no entries
        between two blocks), e.g. the pressures of each harmonic of a linear fluid. The
        matrix is then factorized by block elimination, see :class:`BlockSchur`.
    overwrite
        Dense only: ``a`` may be overwritten by its factors (saves a copy).
    order
        Sparse only, without ``blocks``: an ordering of the unknowns in which ``a`` is
        banded (e.g. ``HarmonicBalance.factor_order``); the LU is computed in this order
        instead of SuperLU's COLAMD ordering. An order of length ``n - 1`` is completed
        with the last unknown (the bordering row).
    levels
        Sparse only, with ``order``: unknowns per level of ``order`` on which ``a`` is
        block tridiagonal (``HarmonicBalance.factor_levels``); the unknowns after the last
        level are a dense border. When the levels save enough work (:func:`choose_levels`)
        the matrix is factorized level by level (:class:`BlockTridiagonalLU`, exact, with
        a growth check), else by SuperLU in ``order``.
    pencils
        Sparse only, with ``blocks``: one :class:`~contband._core.pencil.SymmetricPencil`
        or None per block (the linear DOFs' :math:`K - sM`), see :class:`BlockSchur`.

    Raises
    ------
    SingularJacobianError
        If the matrix is exactly singular or contains non-finite entries.
    """

    def __init__(self, a, blocks=None, overwrite: bool = False, order=None,
                 levels=None, pencils=None) -> None:
        self.sparse = sp.issparse(a)
        self._schur = None
        self._order = None
        self._levels = None
        if self.sparse and blocks:
            schur = BlockSchur(a, blocks, pencils)
            if schur.reliable:
                self._schur = schur
                return
            # a (nearly) singular block, e.g. at an acoustic resonance of the closed box:
            # the coupled matrix is fine, so factorize it as a whole
            log.debug("block elimination inaccurate (residual %.1e); plain sparse LU",
                      schur.block_residual)
        if self.sparse:
            # factorize A^T: the CSR arrays of A are the CSC arrays of A^T (no conversion);
            # solves use A = (A^T)^T. With ``order``, P A^T P^T in that order (NATURAL).
            a = a if isinstance(a, sp.csr_matrix) else sp.csr_matrix(a)
            if not np.all(np.isfinite(a.data)):
                raise SingularJacobianError("the Jacobian contains NaN or inf")
            if order is not None and len(order) == a.shape[0] - 1:
                order = np.append(order, a.shape[0] - 1)
            if order is not None and len(order) == a.shape[0] and levels is not None:
                sizes = choose_levels(levels, a.shape[0], a.nnz)
                if sizes is not None:
                    try:
                        self._levels = BlockTridiagonalLU(a, np.asarray(order), sizes)
                        return
                    except (SingularJacobianError, ValueError) as exc:
                        # a zero pivot inside a level, or levels that do not fit the matrix
                        log.debug("level elimination not used (%s); sparse LU", exc)
            if order is not None and len(order) == a.shape[0]:
                self._order = np.asarray(order)
                data, indices, indptr = _OrderedPattern.permuted(a, self._order)
                at = sp.csc_matrix((data, indices, indptr), shape=a.shape)
                self._lu = _sparse_lu(at, symmetric=False, natural=True)
            else:
                at = sp.csc_matrix((a.data, a.indices, a.indptr), shape=a.shape)
                self._lu = _sparse_lu(at, symmetric=False)
            diag = self._lu.U.diagonal()
        else:
            a = np.asarray(a, dtype=float)
            if not np.isfinite(a).all():
                raise SingularJacobianError("the Jacobian contains NaN or inf")
            # LAPACK getrf directly (the scipy wrappers cost more than a small LU): a C-order
            # array is the Fortran-order transpose, so A^T is factorized in place (of a copy
            # unless ``overwrite``) and solves use A = (A^T)^T
            if not (overwrite and a.flags.c_contiguous):
                a = np.array(a, order="C")
            lu, piv, info = _GETRF(a.T, overwrite_a=True)
            if info < 0:  # pragma: no cover - a bad argument, not a property of the matrix
                raise ValueError(f"getrf: illegal argument {-info}")
            self._lu = (lu, piv)
            diag = np.diag(lu)
        if np.any(diag == 0.0):
            raise SingularJacobianError("the Jacobian is exactly singular")
        self._diag = diag

    @property
    def method(self) -> str:
        """How the matrix was factorized: dense, levels, schur, banded or sparse."""
        if self._schur is not None:
            return "schur"
        if self._levels is not None:
            return "levels"
        if not self.sparse:
            return "dense"
        return "banded" if self._order is not None else "sparse"

    def solve(self, b: np.ndarray) -> np.ndarray:
        """Solve :math:`A x = b`."""
        if self._schur is not None:
            return self._schur.solve(b)
        if self._levels is not None:
            return self._levels.solve(b)
        if self.sparse:
            b = np.asarray(b, dtype=float)
            if self._order is None:
                return self._lu.solve(b, trans="T")
            x = np.empty_like(b)
            x[self._order] = self._lu.solve(b[self._order], trans="T")
            return x
        x, _ = _GETRS(self._lu[0], self._lu[1], b, trans=1)
        return x

    @property
    def det_sign(self) -> int:
        """Sign of :math:`\\det A` (from the LU factors and the permutations)."""
        if self._schur is not None:
            return self._schur.det_sign
        if self._levels is not None:
            return self._levels.det_sign
        s = int(np.prod(np.sign(self._diag)))
        if self.sparse:
            return s * _permutation_parity(self._lu.perm_r) * _permutation_parity(self._lu.perm_c)
        piv = self._lu[1]
        swaps = int(np.count_nonzero(piv != np.arange(piv.size)))
        return s * (-1 if swaps % 2 else 1)


#: Fewest unknowns of a level block: smaller neighbouring levels are merged (a LAPACK call
#: costs about as much as the arithmetic of a block of 50 unknowns).
LEVEL_MIN = 48
#: The levels are used when their LU takes at most this fraction of a dense LU's flops and
#: the blocks are at least :data:`LEVEL_MIN_DENSITY` full (else SuperLU, which skips zeros).
LEVEL_MAX_COST = 0.5
LEVEL_MIN_DENSITY = 0.05


def choose_levels(levels, n: int, nnz: int):
    """The (merged) level sizes to factorize an ``n``-unknown matrix with, or None.

    None when the merged levels are fewer than two, would cost more than
    :data:`LEVEL_MAX_COST` of a dense LU, or the matrix fills less than
    :data:`LEVEL_MIN_DENSITY` of the level blocks (studies/benchmarks/bench_solver.py).
    """
    sizes = merge_levels(levels, LEVEL_MIN)
    if sizes.size < 2 or int(sizes.sum()) > n:
        return None
    m = n - int(sizes.sum())
    b = np.concatenate([[0], sizes, [0]])
    area = float(np.sum(sizes * (b[:-2] + b[1:-1] + b[2:]))) + 2.0 * m * n
    if nnz < LEVEL_MIN_DENSITY * area or block_cost(sizes, n) > LEVEL_MAX_COST:
        return None
    return sizes


def factorize(a, problem=None, overwrite: bool = False) -> Factorization:
    """:class:`Factorization` of ``a`` with the structure a problem declares.

    Reads the optional protocol members ``factor_blocks``, ``factor_order`` and
    ``factor_levels`` of ``problem`` (see :mod:`contband._core.protocols`).
    """
    return Factorization(a, getattr(problem, "factor_blocks", None), overwrite=overwrite,
                         pencils=getattr(problem, "factor_pencils", None),
                         order=getattr(problem, "factor_order", None),
                         levels=getattr(problem, "factor_levels", None))


def _solve_columns(lu, rhs: np.ndarray) -> np.ndarray:
    """``lu.solve(rhs)``, solving each distinct nonzero column once.

    The couplings of a harmonic pair to the rest hold the same columns twice (the cosine
    and the sine rows of a harmonic-diagonal coupling) and zeros in each half.
    """
    if rhs.ndim == 1 or rhs.shape[1] < 2:
        return lu.solve(rhs)
    cols = np.ascontiguousarray(rhs.T)
    nonzero = np.flatnonzero(np.any(cols != 0, axis=1))
    first: dict = {}
    where = np.full(cols.shape[0], -1)
    for j in nonzero:
        where[j] = first.setdefault(cols[j].tobytes(), len(first))
    if len(first) == cols.shape[0]:
        return lu.solve(rhs)
    unique = np.empty(len(first), dtype=np.int64)
    unique[where[nonzero]] = nonzero
    x = np.zeros(rhs.shape, dtype=rhs.dtype)
    if unique.size:
        x[:, nonzero] = lu.solve(np.ascontiguousarray(rhs[:, unique]))[:, where[nonzero]]
    return x


def _sparse_lu(a, symmetric: bool, natural: bool = False):
    """SuperLU of ``a``.

    A symmetric ordering with diagonal pivots when ``a`` is symmetric; the given order
    with ``natural`` (e.g. the DOF-major order of an HB Jacobian: a band); else COLAMD.
    """
    try:
        if symmetric:
            return spla.splu(a, permc_spec="MMD_AT_PLUS_A", diag_pivot_thresh=0.0,
                             options={"SymmetricMode": True})
        if natural:
            return spla.splu(a, permc_spec="NATURAL")
        return spla.splu(a)
    except RuntimeError as exc:  # "Factor is exactly singular"
        raise SingularJacobianError(str(exc)) from None


class BlockSchur:
    r"""Block elimination for a sparse matrix with a block-diagonal part.

    With :math:`P` the union of ``blocks`` and :math:`R` the rest (small: the unknowns
    that couple everything, e.g. the structure, the frequency and the bordering row),

    .. math:: A = \begin{bmatrix} A_{PP} & A_{PR} \\ A_{RP} & A_{RR}\end{bmatrix},\qquad
              \Sigma = A_{RR} - A_{RP}A_{PP}^{-1}A_{PR},

    :math:`A_{PP}` block diagonal. Each block is factorized on its own. A pair block
    ``(c, s)`` whose matrix has the harmonic form :math:`[[A, B], [-B, A]]` (the cosine and
    sine rows of a linear time-invariant operator) is factorized as the complex
    :math:`A + iB` of half the size (:math:`\det = |\det(A + iB)|^2 > 0`), or as the real
    :math:`A` when :math:`B = 0`. The Schur complement :math:`\Sigma` is dense and only as
    large as :math:`R`. A block that does not couple to :math:`R` at all is factorized
    only when a right-hand side reaches it (or its determinant sign is asked for). Exact:
    no approximation is made, only the order of elimination differs from a plain LU.

    Parameters
    ----------
    a
        Square scipy sparse matrix.
    blocks
        Sequence of index arrays (a real block) or pairs ``(c, s)`` of index arrays (a
        cosine/sine pair), disjoint; ``a`` must have no entries between different blocks.
        A pair is checked for the harmonic form when it is factorized; one that is never
        factorized counts as positive in the determinant sign.
    pencils
        Optional, one per block: a :class:`~contband._core.pencil.SymmetricPencil`
        :math:`(K, M)` in the block's local order (of the cosine half for a pair) or None.
        A real block, or a pair of the form :math:`[[A, 0], [0, A]]`, whose values are
        :math:`K - sM` for some shift ``s`` is then solved through the pencil's
        eigenvectors instead of a sparse LU (exact to rounding like the LU; the
        block-residual check and the refinement of :meth:`solve` apply alike).
    """

    def __init__(self, a, blocks, pencils=None) -> None:
        a = a if isinstance(a, sp.csr_matrix) else sp.csr_matrix(a)
        # max|a| (NaN or inf if any entry is), without a temporary of |a|
        self._amax = float(np.maximum(a.data.max(initial=0.0), -a.data.min(initial=0.0)))
        if not np.isfinite(self._amax):
            raise SingularJacobianError("the Jacobian contains NaN or inf")
        if pencils is not None and len(pencils) != len(blocks):
            raise ValueError("one pencil (or None) per factor block")
        self._a = a
        self._plain = None  # whole-matrix LU, the fallback (built on demand)
        pattern = SchurPattern.of(a, blocks)
        if pattern.cross.size and np.any(a.data[pattern.cross]):
            raise ValueError("factor blocks are coupled to each other: the matrix is not "
                             "block diagonal on them (check System.linear_dofs)")
        self._r = pattern.r
        # the values with a zero slot at the end (the pattern's gathers of absent entries)
        data = zero_slot(a)  # a bordered matrix has the slot already
        self._data = data = np.append(a.data, 0.0) if data is None else data
        schur = pattern.rr_matrix(data)
        self._blocks = []
        modal: dict = {}  # blocks solved through one pencil's eigenvectors, by pencil
        worst = 0.0
        coupled = pattern.coupled(data)
        for i, part in enumerate(pattern.parts):
            pencil = None if pencils is None else pencils[i]
            # a block without a nonzero coupling to R is left alone (classified and
            # factorized only on demand)
            if not coupled[i]:
                self._blocks.append(dict(kind=None, part=part, idx=part.idx, x=None, lu=None,
                                         pencil=pencil))
                continue
            b = part.classify(data)
            b["part"], b["pencil"] = part, pencil
            solver = self._pencil_solver(b)
            if solver is not None:
                if id(solver.phi) not in modal:
                    modal[id(solver.phi)] = ModalBlocks(solver.phi)
                b["sign"] = solver.det_sign
                modal[id(solver.phi)].add(b, solver.d, data)
                continue
            b["nz"], rhs, b["a_rb"] = part.couplings(data)
            try:
                b["x"] = self._block_solve(b, rhs)
            except SingularJacobianError:  # the block alone is singular: whole-matrix LU
                worst = np.inf
                break
            worst = max(worst, self._residual(b, rhs, b["x"]))
            schur[:, b["nz"]] -= b["a_rb"] @ b["x"]
            self._blocks.append(b)
        self._modal = list(modal.values())
        # the unknowns of the uncoupled blocks (zero wherever their load is: one test for all)
        idle = [b["idx"] for b in self._blocks if b["x"] is None]
        self._idle = np.concatenate(idle) if idle else np.zeros(0, dtype=np.int64)
        if np.isfinite(worst):
            for g in self._modal:
                g.eliminate(schur)
            # the modal solves are backward stable: their error is the eigendecomposition's
            worst = max([worst] + [e["blk"]["pencil"].backward for g in self._modal
                                   for e in g.entries])
        #: relative residual of the block solves; above 1e-8 the elimination is unreliable
        self.block_residual = worst
        self.reliable = bool(np.isfinite(worst) and worst <= 1e-8)
        if not self.reliable:
            return
        if not np.all(np.isfinite(schur)):
            raise SingularJacobianError("the Schur complement is not finite")
        self._schur = Factorization(schur)

    def _residual(self, b: dict, rhs: np.ndarray, x: np.ndarray) -> float:
        """Relative residual of a block solve."""
        nc = b.get("nc")
        if b["kind"] == "pair":
            z = x[:nc] - 1j * x[nc:]
            r = block_matrix(b) @ z - (rhs[:nc] - 1j * rhs[nc:])
        elif b["kind"] == "pair-real":
            m = block_matrix(b)
            r = np.concatenate([m @ x[:nc] - rhs[:nc], m @ x[nc:] - rhs[nc:]])
        else:
            r = block_matrix(b) @ x - rhs
        scale = np.abs(rhs).max(initial=0.0)
        return float(np.abs(r).max(initial=0.0) / scale) if scale else 0.0

    #: LUs of real blocks by pattern part, with the values they were computed from: a
    #: block that does not change along a branch (the static harmonic of a linear fluid)
    #: is factorized once.
    _kept: dict = {}

    def _lu(self, b: dict):
        if b["kind"] is None:  # an uncoupled block, needed now
            b.update(b["part"].classify(self._data))
        if b["lu"] is None:
            real = b["kind"] == "real"
            kept = BlockSchur._kept.get(id(b["part"])) if real else None
            if kept is not None and kept[0] is b["part"] and \
                    np.array_equal(kept[1], b["vals"]):
                b["lu"], b["sign"] = kept[2], kept[3]
                return b["lu"]
            # a block factorized on demand (for a solve or the determinant sign) through
            # its pencil only if that is at hand: an LU costs less than the eigenvectors
            b["lu"] = lu = self._pencil_solver(b, compute=False)
            if lu is not None:
                b["sign"] = lu.det_sign
                return lu
            sym = b["sym_of"].symmetric(b["vals"])
            b["lu"] = lu = _sparse_lu(block_matrix(b), sym)
            if real:
                diag = lu.U.diagonal()
                if np.any(diag == 0.0):
                    raise SingularJacobianError("the Jacobian is exactly singular")
                b["sign"] = int(np.prod(np.sign(diag))) * _permutation_parity(lu.perm_r) \
                    * _permutation_parity(lu.perm_c)
                if len(BlockSchur._kept) > 64:
                    BlockSchur._kept.clear()
                BlockSchur._kept[id(b["part"])] = (b["part"], b["vals"].copy(), lu,
                                                   b["sign"])
        return b["lu"]

    @staticmethod
    def _pencil_solver(b: dict, compute: bool = True):
        """The block's solver through its pencil's eigenvectors, or None.

        When the problem declared a pencil :math:`K - sM` for the block, the pencil is
        small enough and definite, and the block's values are the pencil's at some shift
        (:mod:`contband._core.pencil`); a complex pair (damped) is left to the LU.
        """
        pencil = b.get("pencil")
        if pencil is None or b["kind"] not in ("real", "pair-real"):
            return None
        eig = pencil.eig(compute)
        if eig is None:
            return None
        s = pencil.shift(b["vals"], b["sym_of"])
        return None if s is None else PencilSolver(eig[0], eig[1], s)

    def _block_solve(self, b: dict, rhs: np.ndarray) -> np.ndarray:
        lu = self._lu(b)
        if b["kind"] == "real":
            return _solve_columns(lu, rhs)
        nc = b["nc"]
        if b["kind"] == "pair-real":  # [[A, 0], [0, A]]: both halves with one real LU
            two = rhs.ndim == 1
            both = _solve_columns(lu, np.column_stack([rhs[:nc], rhs[nc:]]) if two else
                                  np.hstack([rhs[:nc], rhs[nc:]]))
            k = 1 if two else rhs.shape[1]
            out = np.concatenate([both[:, :k], both[:, k:]])
            return out[:, 0] if two else out
        z = _solve_columns(lu, rhs[:nc] - 1j * rhs[nc:])  # z = x_c - i x_s
        return np.concatenate([z.real, -z.imag])

    @property
    def det_sign(self) -> int:
        """Sign of :math:`\\det A`: the real blocks' and the Schur complement's."""
        try:
            return self._det_sign()
        except SingularJacobianError:
            return self._whole().det_sign

    def _det_sign(self) -> int:
        sign = self._schur.det_sign
        for g in self._modal:  # pairs of the form [[A, 0], [0, A]] have det(A)^2 > 0
            for e in g.entries:
                sign *= e["blk"]["sign"] if e["blk"]["kind"] == "real" else 1
        for b in self._blocks:
            # pairs have det = |det(A + iB)|^2 or det(A)^2 > 0 (an uncoupled pair is taken
            # to have the harmonic form it is declared to have; it is checked if factorized)
            if b["kind"] == "real" or (b["kind"] is None and not b["part"].pair):
                self._lu(b)
                sign *= b["sign"]
        return sign

    def solve(self, b: np.ndarray) -> np.ndarray:
        """Solve :math:`A x = b` (``b`` of shape ``(n,)`` or ``(n, k)``).

        One step of iterative refinement when the residual is above 1e-14 of
        :math:`|b| + \\max|A|\\,|x|` (a backward error of a plain LU's size): the blocks are
        factorized with diagonal pivots (symmetric mode), which can leave a relative
        residual of 1e-10 on indefinite blocks.
        """
        b = np.asarray(b, dtype=float)
        try:
            x = self._solve(b)
        except SingularJacobianError:  # an uncoupled block, factorized now, is singular
            return self._whole().solve(b)
        bmax = np.abs(b).max(initial=0.0)
        r = b - self._a @ x
        if np.abs(r).max(initial=0.0) <= 1e-14 * (bmax + self._amax * np.abs(x).max(
                initial=0.0)):
            return x
        x = x + self._solve(r)
        scale = bmax + self._amax * np.abs(x).max(initial=0.0)
        if np.abs(b - self._a @ x).max(initial=0.0) <= 1e-12 * scale:
            return x
        # still inaccurate (a lazily factorized block near singular): plain LU
        return self._whole().solve(b)

    def _whole(self) -> Factorization:
        """Plain LU of the whole matrix, the fallback (built once)."""
        if self._plain is None:
            self._plain = Factorization(self._a)
        return self._plain

    def _solve(self, b: np.ndarray) -> np.ndarray:
        vec = b.ndim == 1
        b2 = b[:, None] if vec else b
        x = np.zeros_like(b2)  # the uncoupled blocks without load stay zero
        rhs = b2[self._r].copy()
        modal = [g.forward(b2, rhs) for g in self._modal]
        idle = not np.any(b2[self._idle])  # no uncoupled block has a load
        ys = []
        for blk in self._blocks:
            if blk["x"] is None and idle:
                ys.append(None)
                continue
            part = b2[blk["idx"]]
            if blk["x"] is None and not np.any(part):
                y = None
            else:
                y = self._block_solve(blk, part)
            if blk["x"] is not None:
                rhs -= blk["a_rb"] @ y
            ys.append(y)
        xr = self._schur.solve(rhs)
        x[self._r] = xr
        for g, y in zip(self._modal, modal):
            g.back(y, xr, x)
        for blk, y in zip(self._blocks, ys):
            if y is not None:
                x[blk["idx"]] = y if blk["x"] is None else y - blk["x"] @ xr[blk["nz"]]
        return x[:, 0] if vec else x


class _OrderedPattern:
    """Symmetric permutation ``P A P^T`` of CSR matrices with one fixed pattern (cached).

    The permuted structure and the gather of the values are computed once per pattern;
    each matrix then costs one gather of its values.
    """

    _cache: dict = {}

    def __init__(self, a: sp.csr_matrix, order: np.ndarray) -> None:
        n = a.shape[0]
        inv = np.empty(n, dtype=np.int64)
        inv[order] = np.arange(n)
        rows = inv[np.repeat(np.arange(n), np.diff(a.indptr))]
        cols = inv[a.indices]
        self.gather = np.argsort(rows * n + cols, kind="stable")
        self.indices = cols[self.gather].astype(np.int32)
        self.indptr = np.concatenate([[0], np.cumsum(np.bincount(rows, minlength=n))]
                                     ).astype(np.int32)
        self.key = (a.indptr.copy(), a.indices.copy(), np.asarray(order).copy())

    @classmethod
    def permuted(cls, a: sp.csr_matrix, order: np.ndarray):
        """``(data, indices, indptr)`` of ``P A P^T`` in CSR."""
        k = (a.shape[0], a.nnz)
        hit = cls._cache.get(k)
        if hit is None or not (np.array_equal(hit.key[0], a.indptr)
                               and np.array_equal(hit.key[1], a.indices)
                               and np.array_equal(hit.key[2], order)):
            if len(cls._cache) > 16:
                cls._cache.clear()
            hit = cls._cache[k] = cls(a, order)
        return a.data[hit.gather], hit.indices, hit.indptr
