"""Append-only journal of archive changes: survives SIGKILL at any byte.

Each record is one frame ``MAGIC | length (u64) | crc32 (u32) | header length (u32) |
header (JSON) | arrays (raw bytes)``, written with one ``os.write`` on an ``O_APPEND``
descriptor (and ``fsync``'d when ``durable``). A process killed mid-write leaves at most
one torn frame at the end; :func:`records` stops at the first frame that is short or
fails its CRC, so every complete frame -- every finished point -- is read back, and a
writer that continues the journal first truncates the torn tail.

The header is the record itself with each ``numpy.ndarray`` replaced by
``{"__nd__": i}`` (dtype and shape listed under ``"__arrays__"``) and each complex by
``{"__c__": [re, im]}``; floats use Python's shortest round-trip repr, so a record
reads back bit for bit.
"""

from __future__ import annotations

import json
import os
import struct
import zlib
from collections.abc import Iterator
from typing import Any

import numpy as np

MAGIC = b"CBJ2"
_FRAME = struct.Struct("<4sQII")


def pack(rec: dict[str, Any]) -> bytes:
    """One frame for ``rec`` (a JSON-like dict that may hold arrays and complexes)."""
    arrays: list[np.ndarray] = []

    def enc(o):
        if isinstance(o, np.ndarray):
            arrays.append(np.ascontiguousarray(o))
            return {"__nd__": len(arrays) - 1}
        if isinstance(o, dict):
            return {k: enc(v) for k, v in o.items()}
        if isinstance(o, (list, tuple)):
            return [enc(v) for v in o]
        if isinstance(o, (complex, np.complexfloating)):
            return {"__c__": [float(o.real), float(o.imag)]}
        if isinstance(o, np.generic):
            return o.item()
        return o

    body = enc(rec)
    body["__arrays__"] = [[a.dtype.str, list(a.shape)] for a in arrays]
    head = json.dumps(body, separators=(",", ":")).encode()
    payload = head + b"".join(a.tobytes() for a in arrays)
    return _FRAME.pack(MAGIC, len(payload), zlib.crc32(payload), len(head)) + payload


def _unpack(payload: bytes, head_len: int) -> dict[str, Any]:
    body = json.loads(payload[:head_len])
    arrays = []
    pos = head_len
    for dtype, shape in body.pop("__arrays__"):
        dt = np.dtype(dtype)
        n = int(np.prod(shape)) * dt.itemsize
        arrays.append(np.frombuffer(payload[pos:pos + n], dtype=dt).reshape(shape).copy())
        pos += n

    def dec(o):
        if isinstance(o, dict):
            if "__nd__" in o and len(o) == 1:
                return arrays[o["__nd__"]]
            if "__c__" in o and len(o) == 1:
                return complex(*o["__c__"])
            return {k: dec(v) for k, v in o.items()}
        if isinstance(o, list):
            return [dec(v) for v in o]
        return o

    return dec(body)


def records(path, start: int = 0) -> Iterator[tuple[int, dict[str, Any]]]:
    """Yield ``(end offset, record)`` for every complete frame from byte ``start``."""
    try:
        f = open(path, "rb")  # noqa: SIM115 - closed below
    except FileNotFoundError:
        return
    with f:
        f.seek(start)
        pos = start
        while True:
            frame = f.read(_FRAME.size)
            if len(frame) < _FRAME.size:
                return
            magic, length, crc, head_len = _FRAME.unpack(frame)
            if magic != MAGIC or head_len > length:
                return
            payload = f.read(length)
            if len(payload) < length or zlib.crc32(payload) != crc:
                return
            pos += _FRAME.size + length
            try:
                rec = _unpack(payload, head_len)
            except (ValueError, KeyError, TypeError):
                return
            yield pos, rec


class Journal:
    """An open journal: :meth:`append` writes one frame and returns the new length."""

    def __init__(self, path, *, truncate_to: int | None = None, durable: bool = False) -> None:
        self.path = os.fspath(path)
        self.durable = durable
        flags = os.O_WRONLY | os.O_CREAT | os.O_APPEND
        self.fd = os.open(self.path, flags, 0o644)
        if truncate_to is not None:
            os.ftruncate(self.fd, truncate_to)
        self.length = os.fstat(self.fd).st_size

    def append(self, rec: dict[str, Any]) -> int:
        """Write ``rec`` (one ``os.write``); return the journal length after it."""
        frame = pack(rec)
        view = memoryview(frame)
        while view:  # a short write (signal) continues where it stopped
            n = os.write(self.fd, view)
            view = view[n:]
        if self.durable:
            os.fsync(self.fd)
        self.length += len(frame)
        return self.length

    def close(self) -> None:
        """Close the descriptor."""
        if self.fd >= 0:
            os.close(self.fd)
            self.fd = -1
