"""Real FFTs along the time axis with plans built once (pyfftw), numpy.fft as fallback.

This is the only module that imports pyfftw. Transforms act on axis 0 of 2-D arrays
of shape ``(n_time, m)`` (forward) or ``(n_time // 2 + 1, m)`` (backward).
"""

from __future__ import annotations

import importlib.util
import sys
import threading
import warnings
from functools import lru_cache

import numpy as np

from contband._core import scope

#: Whether pyfftw is installed (it is imported at the first transform, see :func:`_pyfftw`).
HAS_PYFFTW = importlib.util.find_spec("pyfftw") is not None
if not HAS_PYFFTW:  # pragma: no cover - exercised only without pyfftw
    warnings.warn(
        "pyfftw is not installed; contband falls back to numpy.fft (slower). "
        "Install it with 'pip install pyfftw'.",
        RuntimeWarning,
        stacklevel=2,
    )


@lru_cache(maxsize=1)
def _pyfftw():
    """``pyfftw`` with its ``builders``, imported on first use.

    ``import pyfftw`` also imports ``pyfftw.interfaces``, which imports ``dask.array``
    (0.4 s) whenever dask is installed, for an interface contband does not use. Unless
    dask.array is loaded already, ``dask.array.fft`` is marked unavailable while pyfftw
    loads (a ``None`` entry in ``sys.modules``: the import fails at once, without loading
    dask), so pyfftw skips that interface; ``import pyfftw.interfaces.dask_fft`` still
    works afterwards.
    """
    hide = "dask.array" not in sys.modules and "dask.array.fft" not in sys.modules
    if hide:
        sys.modules["dask.array.fft"] = None  # type: ignore[assignment]
    try:
        import pyfftw
        import pyfftw.builders
    finally:
        if hide and sys.modules.get("dask.array.fft", 0) is None:
            del sys.modules["dask.array.fft"]
    return pyfftw


def _plans(n_time: int, m: int):
    """Forward and inverse real-FFT plans for ``(n_time, m)`` arrays (cached per thread).

    A pyfftw plan owns its input and output arrays, so two threads must not share one
    (tasks of a thread pool would otherwise overwrite each other's transforms).
    """
    return _thread_plans(n_time, m, threading.get_ident())


#: FFTW's planner rigour. ``FFTW_ESTIMATE`` picks the algorithm by rules, the same in
#: every run; ``FFTW_MEASURE``/``PATIENT`` time candidates and may pick another one in
#: the next run (other rounding: results not reproducible bit for bit). The cost of
#: estimating is measured in ``studies/benchmarks/bench_fft_planning.py``.
PLANNER_EFFORT = "FFTW_ESTIMATE"
_planning = threading.Lock()


@lru_cache(maxsize=256)
def _thread_plans(n_time: int, m: int, thread: int):
    """The plans, made without any wisdom of the process.

    FFTW reuses the process's wisdom for a size even in an estimated plan: after the
    user's (or another library's) ``FFTW_MEASURE`` or ``PATIENT`` plan of the same shape,
    an estimated plan took the timed algorithm and its rounding (measured: 128 x 50
    transforms differed by 9e-15). Estimated plans add no wisdom, so there is none unless
    someone else planned or imported it; then it is set aside while contband plans and
    put back unchanged. Whether there is any is read once per run
    (:mod:`contband._core.scope`): reading FFTW's wisdom costs 10-20 ms, planning 0.2 ms.
    """
    pyfftw = _pyfftw()
    with _planning:
        saved = scope.cached("fftw wisdom", _foreign_wisdom)
        if saved is not None:
            pyfftw.forget_wisdom()
        try:
            a = pyfftw.empty_aligned((n_time, m), dtype="float64")
            fwd = pyfftw.builders.rfft(a, axis=0, threads=1, planner_effort=PLANNER_EFFORT,
                                       avoid_copy=False)
            c = pyfftw.empty_aligned((n_time // 2 + 1, m), dtype="complex128")
            inv = pyfftw.builders.irfft(c, n=n_time, axis=0, threads=1,
                                        planner_effort=PLANNER_EFFORT, avoid_copy=False)
        finally:
            if saved is not None:
                pyfftw.forget_wisdom()
                pyfftw.import_wisdom(saved)
    return fwd, inv


def _foreign_wisdom():
    """The process's FFTW wisdom if it has any entry (someone planned by timing), else None."""
    wisdom = _pyfftw().export_wisdom()
    return wisdom if any(w.count(b"(") > 1 for w in wisdom) else None


def rfft(x: np.ndarray) -> np.ndarray:
    """Unnormalised real FFT along axis 0, :math:`\\sum_t x_t e^{-2\\pi i kt/N}`."""
    if not HAS_PYFFTW:
        return np.fft.rfft(x, axis=0)
    x2 = x.reshape(x.shape[0], -1)
    out = _plans(x2.shape[0], x2.shape[1])[0](x2)
    return out.reshape((out.shape[0],) + x.shape[1:]).copy()


def irfft(c: np.ndarray, n_time: int) -> np.ndarray:
    """Inverse real FFT along axis 0 with numpy's normalisation (``1/N``)."""
    if not HAS_PYFFTW:
        return np.fft.irfft(c, n=n_time, axis=0)
    c2 = c.reshape(c.shape[0], -1)
    if c2.shape[0] != n_time // 2 + 1:
        full = np.zeros((n_time // 2 + 1, c2.shape[1]), dtype=complex)
        full[: c2.shape[0]] = c2
        c2 = full
    out = _plans(n_time, c2.shape[1])[1](c2)
    return out.reshape((n_time,) + c.shape[1:]).copy()
