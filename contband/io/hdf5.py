"""The HDF5 layout of contband archives; the only module that imports h5py.

Layout ``format_version = 2`` (readable with plain h5py; every JSON attribute is a
string holding one JSON value)::

    /                                 attrs: format_version = 2, kind = "contband archive",
                                      contband_version, created, updated, command (JSON
                                      list), host, python, journal_id, journal_offset
    /branches/<name>/                 attrs: status (Status name), message, success,
                                      analysis, model, model_class (module:qualname),
                                      parameters (JSON), settings (JSON), call (JSON:
                                      how to compute it again), first_index, n_points
        index, s, lam                 (n,) dimension scales of every per-point dataset
        table/<column>                (n,) one per scalar result: F, frequency, amplitude,
                                      harmonics, epsilon2, omega, xi, velocity, ...,
                                      and the state ds, iterations, det_sign
        table/label                   (n,) '' or LP, BP, PD, NS, UZ, EP, ...
        states/coefficients           (n, 2 H_max + 1, n_dof), zero-padded (exact: the
                                      higher harmonics of a point with H < H_max are 0)
        states/u, states/tangent      (n, max size), zero-padded; states/size (n,)
        states/multipliers            (n, m) complex, NaN-padded (with stability)
        states/control                (n, 10) the harmonic control's state after each
                                      point (for an exact resume; row of zeros: none)
        special/index, special/label  the labelled points
    /surfaces/<name>/                 attrs: parameter, settings (JSON)
        tasks/name, tasks/value, tasks/status, tasks/message, tasks/attempts, tasks/call
        branches/<task>/              as /branches/<name>/
    /modes/<column>                   linear modes (contband modes --out)

Files of ``format_version = 1`` (per-branch flat datasets) are still read. Files are
always written whole (:func:`encode` builds them in memory; HDF5 never writes to disk,
so a full disk is an ordinary ``OSError`` in the caller, never a crash in HDF5).
"""

from __future__ import annotations

import io
import json
import math
import os
from typing import Any

import numpy as np

from contband._core.errors import ArchiveError, ArchiveFormatError
from contband.io.records import (
    ARRAYS,
    INT_COLUMNS,
    STATE_COLUMNS,
    ArchiveState,
    BranchRecord,
    SurfaceRecord,
    columns,
    stacked,
)

FORMAT_VERSION = 2
#: Versions :func:`decode` reads.
READABLE = (1, 2)
KIND = "contband archive"
#: h5py and its string dtype, imported on first use (:func:`_load`): ``import contband``
#: should not pay for h5py (about 0.1 s) when nothing is read or written.
h5py: Any = None
_STR: Any = None


def _load() -> None:
    global h5py, _STR
    if h5py is None:
        import h5py as module

        h5py, _STR = module, module.string_dtype()


def dumps(obj: Any) -> str:
    """JSON for attributes (numpy scalars and arrays become numbers and lists)."""
    def default(o):
        if isinstance(o, np.generic):
            return o.item()
        if isinstance(o, np.ndarray):
            return o.tolist()
        if isinstance(o, complex):
            return [o.real, o.imag]
        return str(o)
    return json.dumps(obj, default=default, sort_keys=True)


# -- writing --------------------------------------------------------------------------
def encode(state: ArchiveState) -> bytes:
    """The whole archive as the bytes of an HDF5 file."""
    _load()
    buf = io.BytesIO()
    # libver v110: object headers and the superblock carry checksums (a flipped byte in
    # the file's structure is detected); every dataset has the Fletcher-32 filter
    with h5py.File(buf, "w", libver=("v110", "latest")) as f:
        f.attrs["format_version"] = FORMAT_VERSION
        f.attrs["kind"] = KIND
        for k, v in state.attrs.items():
            f.attrs[k] = v if isinstance(v, (str, int, float)) else dumps(v)
        g = f.create_group("branches")
        for name, rec in state.branches.items():
            _write_branch(g.create_group(name), rec)
        if state.surfaces:
            s = f.create_group("surfaces")
            for name, sur in state.surfaces.items():
                _write_surface(s.create_group(name), sur)
        if state.modes is not None:
            m = f.create_group("modes")
            for k, v in state.modes["columns"].items():
                _dataset(m, k, data=np.asarray(v))
            for k, v in state.modes["attrs"].items():
                m.attrs[k] = v if isinstance(v, (str, int, float)) else dumps(v)
    return buf.getvalue()


def _dataset(g: h5py.Group, name: str, data, **kw) -> h5py.Dataset:
    """A dataset with a Fletcher-32 checksum: reading damaged numbers fails, never lies."""
    data = np.asarray(data) if not isinstance(data, np.ndarray) else data
    if data.ndim and data.size and data.dtype != object:
        kw.update(fletcher32=True, chunks=True)
    ds = g.create_dataset(name, data=data, **kw)
    if data.dtype == object:  # HDF5 filters no text: a CRC of its own, checked by _need
        ds.attrs["crc32"] = _text_crc(data)
    return ds


def _text_crc(values) -> int:
    import zlib

    text = "\x1f".join(v.decode() if isinstance(v, bytes) else str(v)
                        for v in np.asarray(values, dtype=object).ravel())
    return zlib.crc32(text.encode())


def _write_branch(g: h5py.Group, rec: BranchRecord) -> None:
    pts = rec.points
    n = len(pts)
    for k, v in rec.attrs.items():
        g.attrs[k] = v if isinstance(v, (str, int, float)) and k not in _JSON_ATTRS \
            else dumps(v)
    g.attrs["n_points"] = n
    scales = {"index": np.arange(n, dtype=np.int64),
              "s": np.array([p["s"] for p in pts], dtype=float),
              "lam": np.array([p["lam"] for p in pts], dtype=float)}
    for k, v in scales.items():
        _dataset(g, k, data=v)
        g[k].make_scale(k)

    def attach(ds) -> None:
        for k in scales:
            ds.dims[0].attach_scale(g[k])

    t = g.create_group("table")
    for k, arr in columns(pts).items():
        attach(_dataset(t, k, data=arr))
    labels = [p["label"] for p in pts]
    attach(_dataset(t, "label", data=np.array(labels, dtype=object), dtype=_STR))
    st = g.create_group("states")
    for key in ARRAYS:
        arr = stacked(pts, key)
        if arr is not None:
            attach(_dataset(st, key, data=arr))
    sizes = [0 if p["u"] is None else np.size(p["u"]) for p in pts]
    _dataset(st, "size", data=np.array(sizes, dtype=np.int64))
    sp = g.create_group("special")
    idx = [i for i, lb in enumerate(labels) if lb]
    _dataset(sp, "index", data=np.array(idx, dtype=np.int64))
    _dataset(sp, "label", data=np.array([labels[i] for i in idx], dtype=object),
                      dtype=_STR)


def _write_surface(g: h5py.Group, sur: SurfaceRecord) -> None:
    g.attrs["parameter"] = sur.parameter
    for k, v in sur.attrs.items():
        g.attrs[k] = v if isinstance(v, (str, int, float)) else dumps(v)
    t = g.create_group("tasks")
    tasks = sur.tasks
    _dataset(t, "name", data=np.array([x["name"] for x in tasks], dtype=object),
                     dtype=_STR)
    _dataset(t, "value", data=np.array([x.get("value", math.nan) for x in tasks],
                                            dtype=float))
    for k in ("status", "message"):
        _dataset(t, k, data=np.array([x.get(k, "") for x in tasks], dtype=object),
                         dtype=_STR)
    _dataset(t, "attempts", data=np.array([x.get("attempts", 0) for x in tasks],
                                               dtype=np.int64))
    _dataset(t, "call", data=np.array([dumps(x.get("call")) for x in tasks],
                                           dtype=object), dtype=_STR)
    b = g.create_group("branches")
    for name, rec in sur.branches.items():
        _write_branch(b.create_group(name), rec)


# -- reading --------------------------------------------------------------------------
def _open(path) -> h5py.File:
    """Open ``path`` for reading, turning every failure into one :class:`ArchiveError`."""
    p = os.fspath(path)
    if not os.path.exists(p):
        raise ArchiveError(f"{p}: no such file")
    if os.path.isdir(p):
        raise ArchiveError(f"{p} is a directory, not an archive")
    if not os.path.isfile(p):  # a FIFO or device: reading it could block for ever
        raise ArchiveError(f"{p} is not a regular file (a FIFO, socket or device)")
    if os.path.getsize(p) == 0:
        raise ArchiveFormatError(f"{p} is empty, not a contband archive")
    _load()
    if not os.access(p, os.R_OK):
        raise ArchiveError(f"{p} cannot be read (permission denied)")
    try:
        hdf = h5py.is_hdf5(p)
    except Exception as exc:  # noqa: BLE001 - unreadable
        raise ArchiveError(f"{p} cannot be read: {_first_line(exc)}") from None
    if not hdf:
        raise ArchiveFormatError(f"{p} is not an HDF5 file (not a contband archive)")
    try:
        return h5py.File(p, "r")
    except Exception as exc:  # noqa: BLE001 - OSError, or RuntimeError of a damaged file
        raise ArchiveFormatError(f"{p} cannot be read as HDF5 (truncated or damaged): "
                                 f"{_first_line(exc)}") from None


def version_of(f: h5py.File, path) -> int:
    """The file's ``format_version``, checked; the one place versions are dispatched."""
    if "format_version" not in f.attrs:
        raise ArchiveFormatError(f"{path} is not a contband archive (no format_version)")
    v = f.attrs["format_version"]
    if isinstance(v, bytes):
        v = v.decode(errors="replace")
    if isinstance(v, np.generic):
        v = v.item()
    try:
        ok = float(v) == int(float(v)) and not isinstance(v, (bool, np.bool_))
    except (TypeError, ValueError, OverflowError):
        ok = False
    if not ok:
        raise ArchiveFormatError(f"{path}: format_version {v!r} is not an integer; "
                                 f"this contband reads versions "
                                 f"{', '.join(map(str, READABLE))}")
    n = int(float(v))
    if n not in READABLE:
        newer = " (written by a newer contband?)" if n > FORMAT_VERSION else ""
        raise ArchiveFormatError(f"{path} has format_version {n}{newer}; this contband "
                                 f"reads versions {', '.join(map(str, READABLE))}")
    return n


def is_archive(path) -> bool:
    """True when ``path`` is an HDF5 file with a ``format_version`` attribute."""
    _load()
    try:
        if not os.path.isfile(os.fspath(path)) or not h5py.is_hdf5(os.fspath(path)):
            return False
        with h5py.File(os.fspath(path), "r") as f:
            return "format_version" in f.attrs
    except Exception:  # noqa: BLE001 - a damaged file is not an archive one can use
        return False


def decode(path) -> ArchiveState:
    """Read a whole archive (any readable version) into an :class:`ArchiveState`."""
    f = _open(path)
    try:
        version = version_of(f, path)
        try:
            return _decode_v1(f, path) if version == 1 else _decode_v2(f, path)
        except (KeyError, ValueError, TypeError, IndexError) as exc:
            raise ArchiveFormatError(f"{path} is not a valid format_version {version} "
                                     f"archive: {type(exc).__name__}: "
                                     f"{_first_line(exc)}") from None
    except ArchiveError:
        raise
    except Exception as exc:  # noqa: BLE001 - HDF5 errors of a damaged file (RuntimeError)
        raise ArchiveFormatError(f"{path} is damaged: HDF5 cannot read it "
                                 f"({type(exc).__name__}: {_first_line(exc)})") from None
    finally:
        try:
            f.close()
        except Exception:  # noqa: BLE001 - closing a damaged file may fail as well
            pass


def _first_line(exc: BaseException) -> str:
    text = str(exc).strip().splitlines()
    return text[0][:200] if text else ""


def _attr(g, key, path, default=None, parse=False):
    if key not in g.attrs:
        if default is not None:
            return default
        raise ArchiveFormatError(f"{path}: {g.name} lacks the attribute '{key}'")
    v = g.attrs[key]
    if isinstance(v, bytes):
        v = v.decode()
    if isinstance(v, np.generic):
        v = v.item()
    if parse:
        try:
            return json.loads(v)
        except (TypeError, ValueError):
            raise ArchiveFormatError(f"{path}: attribute '{key}' of {g.name} is not valid "
                                     f"JSON") from None
    return v


def _need(g, key, path):
    if key not in g:
        raise ArchiveFormatError(f"{path}: {g.name} lacks the dataset '{key}'")
    ds = g[key]
    value = ds[()]
    if "crc32" in ds.attrs and int(ds.attrs["crc32"]) != _text_crc(value):
        raise ArchiveFormatError(f"{path} is damaged: the text of {ds.name} fails its "
                                 f"checksum")
    return value


def _strings(a) -> list[str]:
    return [s.decode() if isinstance(s, bytes) else str(s) for s in np.asarray(a).ravel()]


_JSON_ATTRS = ("settings", "parameters", "call")


def _read_attrs(g, path) -> dict[str, Any]:
    out = {}
    for k in g.attrs:
        out[k] = _attr(g, k, path, parse=k in _JSON_ATTRS)
    return out


def _decode_v2(f, path) -> ArchiveState:
    st = ArchiveState({k: _attr(f, k, path) for k in f.attrs})
    if "branches" not in f and "modes" not in f and "surfaces" not in f:
        raise ArchiveFormatError(f"{path} is not a contband archive (no /branches)")
    for name, g in f.get("branches", {}).items():
        st.branches[name] = _read_branch(g, path)
    for name, g in f.get("surfaces", {}).items():
        t = g["tasks"] if "tasks" in g else None
        if t is None:
            raise ArchiveFormatError(f"{path}: {g.name} lacks the group 'tasks'")
        names = _strings(_need(t, "name", path))
        values = _need(t, "value", path)
        status = _strings(_need(t, "status", path))
        message = _strings(_need(t, "message", path))
        attempts = _need(t, "attempts", path)
        calls = []
        for c in _strings(_need(t, "call", path)):
            try:
                calls.append(json.loads(c))
            except ValueError:
                raise ArchiveFormatError(f"{path}: a task call of {g.name} is not valid "
                                         f"JSON") from None
        tasks = [{"name": n, "value": float(v), "status": s, "message": m,
                  "attempts": int(a), "call": c}
                 for n, v, s, m, a, c in zip(names, values, status, message, attempts, calls)]
        attrs = {k: _attr(g, k, path, parse=k == "settings") for k in g.attrs
                 if k != "parameter"}
        sur = SurfaceRecord(name, str(_attr(g, "parameter", path, default="")), attrs, tasks)
        for bn, bg in g.get("branches", {}).items():
            sur.branches[bn] = _read_branch(bg, path)
        st.surfaces[name] = sur
    if "modes" in f:
        m = f["modes"]
        st.modes = {"columns": {k: m[k][()] for k in m},
                    "attrs": {k: _attr(m, k, path) for k in m.attrs}}
    return st


def _read_branch(g, path) -> BranchRecord:
    attrs = _read_attrs(g, path)
    for k in ("status", "settings"):
        if k not in attrs:
            raise ArchiveFormatError(f"{path}: {g.name} lacks the attribute '{k}'")
    lam, s = _need(g, "lam", path), _need(g, "s", path)
    t = g["table"] if "table" in g else None
    if t is None:
        raise ArchiveFormatError(f"{path}: {g.name} lacks the group 'table'")
    labels = _strings(_need(t, "label", path))
    state = {k: _need(t, k, path) for k in STATE_COLUMNS}
    cols = {k: t[k][()] for k in t if k not in STATE_COLUMNS and k != "label"}
    n = len(labels)
    if len(lam) != n or len(s) != n or any(len(c) != n for c in cols.values()):
        raise ArchiveFormatError(f"{path}: {g.name} has datasets of different lengths")
    states = g["states"] if "states" in g else {}
    sizes = states["size"][()] if "size" in states else None
    arrays = {k: states[k][()] if k in states else None for k in ARRAYS}
    pts = []
    for i in range(n):
        rec = {"lam": float(lam[i]), "s": float(s[i]), "ds": float(state["ds"][i]),
               "iterations": int(state["iterations"][i]),
               "det_sign": int(state["det_sign"][i]), "label": labels[i],
               "data": {k: _item(v[i], k) for k, v in cols.items()}}
        for k, a in arrays.items():
            if a is None:
                rec[k] = None
            elif k in ("u", "tangent"):
                m = int(sizes[i]) + (1 if k == "tangent" else 0) if sizes is not None \
                    else a.shape[1]
                rec[k] = a[i, :m].copy()
            elif k == "coefficients":
                h = int(rec["data"].get("harmonics", -1))
                rec[k] = a[i, : 2 * h + 1].copy() if h >= 0 else a[i].copy()
            elif k == "control":  # the harmonic control's state; first entry 1 = present
                rec[k] = a[i].copy() if a.shape[1] and a[i, 0] == 1.0 else None
            else:
                row = a[i]
                rec[k] = None if np.all(np.isnan(row)) else row[~np.isnan(row)].copy()
        pts.append(rec)
    return BranchRecord(g.name.rsplit("/", 1)[-1], attrs, pts)


def _item(v, key):
    v = v.item() if isinstance(v, np.generic) else v
    if key in INT_COLUMNS and isinstance(v, int) and v == -1:
        return math.nan
    return v


def _decode_v1(f, path) -> ArchiveState:
    """Version 1: per-branch flat datasets (contband before the archive rewrite)."""
    if "branches" not in f:
        raise ArchiveFormatError(f"{path} is not a contband archive (no /branches)")
    st = ArchiveState({k: _attr(f, k, path) for k in f.attrs})
    for name, g in f["branches"].items():
        labels = _strings(_need(g, "label", path))
        skip = {"label", "coefficients", "multipliers", "lam", "s", "iterations", "det_sign"}
        cols = {k: g[k][()] for k in g if k not in skip}
        lam = _need(g, "lam", path)
        s = g["s"][()] if "s" in g else np.zeros(len(labels))
        it = g["iterations"][()] if "iterations" in g else np.zeros(len(labels), int)
        det = g["det_sign"][()] if "det_sign" in g else np.zeros(len(labels), int)
        coeffs = g["coefficients"][()] if "coefficients" in g else None
        mults = g["multipliers"][()] if "multipliers" in g else None
        pts = []
        for i in range(len(labels)):
            pts.append({"lam": float(lam[i]), "s": float(s[i]), "ds": 0.0,
                        "iterations": int(it[i]), "det_sign": int(det[i]),
                        "label": labels[i],
                        "data": {k: _item(v[i], k) for k, v in cols.items()},
                        "u": None, "tangent": None,
                        "coefficients": None if coeffs is None else coeffs[i],
                        "multipliers": None if mults is None or np.all(np.isnan(mults[i]))
                        else mults[i][~np.isnan(mults[i])]})
        attrs = _read_attrs(g, path)
        attrs.setdefault("settings", {})
        st.branches[name] = BranchRecord(name, attrs, pts)
    return st
