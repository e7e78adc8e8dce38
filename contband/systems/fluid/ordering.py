r"""Fill-reducing order of the unknowns of a structured grid: geometric nested dissection.

The sparse LU (or Cholesky) factors of a 3-D finite-element matrix fill in; how much
depends on the order of the unknowns. Nested dissection is the classical optimal order for
a grid (George 1973; fill :math:`O(n^{4/3})`, work :math:`O(n^2)` in 3-D): cut the grid by
a plane of nodes (the separator) into two halves that share no element, order each half
recursively and the separator last. On a structured grid the separators are index planes,
so the order comes from the nodes' grid indices alone, without a graph partitioner.

On the air box of the band (:class:`~contband.systems.fluid.mesh.BoxMesh`; the loaded
symmetry class of graded level 3, half model, 22 470 unknowns) the LU factors have 10.4 M
nonzeros against 18.7 M in SuperLU's minimum-degree order (``MMD_AT_PLUS_A``) and 28.2 M
in its default (``COLAMD``), and the factorization is 3.3 and 6.5 times faster
(studies/benchmarks/bench_static_added_mass.py ``--orders``; tests/test_static_solve.py
checks the fill on a small box).
"""

from __future__ import annotations

import numpy as np

#: Parts of at most this many nodes are not cut further (their own order is kept).
LEAF = 64


def nested_dissection(ijk: np.ndarray, leaf: int = LEAF) -> np.ndarray:
    """Nested-dissection order of nodes with integer grid indices.

    Parameters
    ----------
    ijk
        Grid indices of the nodes, shape ``(n, d)`` (any ``d``; several nodes may share
        an index, e.g. the two copies of a slit node: they go to the same part).
    leaf
        Parts of at most ``leaf`` nodes keep their given order.

    Returns
    -------
    numpy.ndarray
        A permutation ``order`` of ``0 .. n-1``: ``A[order][:, order]`` is the matrix in
        the new order. Each part is cut at the median index plane of its longest extent;
        the plane's nodes follow both halves. With couplings only between nodes whose
        indices differ by at most one (trilinear elements) the plane is a separator.
    """
    ijk = np.asarray(ijk)
    parts: list[np.ndarray] = []
    stack = [(np.arange(ijk.shape[0]), False)]
    # iterative post-order: a part is pushed as (separator, True) below its two halves
    while stack:
        idx, done = stack.pop()
        if done or idx.size <= leaf:
            parts.append(idx)
            continue
        pts = ijk[idx]
        lo, hi = pts.min(axis=0), pts.max(axis=0)
        axis = int(np.argmax(hi - lo))
        if hi[axis] - lo[axis] < 2:  # no interior plane left to cut at
            parts.append(idx)
            continue
        c = pts[:, axis]
        cut = min(max(int(np.median(c)), lo[axis] + 1), hi[axis] - 1)
        stack.append((idx[c == cut], True))
        stack.append((idx[c > cut], False))
        stack.append((idx[c < cut], False))
    return np.concatenate(parts) if parts else np.zeros(0, dtype=np.int64)
