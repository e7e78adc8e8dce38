"""Memory available to a run, and the check that refuses a request before it starts.

A request whose estimated peak memory (:meth:`contband.systems._base.System.memory_estimate`,
:meth:`~contband.systems._base.System.analysis_memory`) exceeds the memory available is
refused with a :class:`~contband._core.errors.ResourceError` naming both numbers, instead
of a ``MemoryError`` (or the machine swapping) after minutes of work.

The available memory is the smallest of ``MemAvailable`` (``/proc/meminfo``), the
cgroup limit minus its usage, and the environment variable ``CONTBAND_MEMORY_LIMIT``
(bytes, or a number with a unit such as ``2GiB``; for tests and shared machines).
"""

from __future__ import annotations

import os
import re

from contband._core.errors import ParameterError, ResourceError

_UNITS = {"": 1, "b": 1, "k": 1e3, "kb": 1e3, "kib": 2**10, "m": 1e6, "mb": 1e6,
          "mib": 2**20, "g": 1e9, "gb": 1e9, "gib": 2**30, "t": 1e12, "tb": 1e12,
          "tib": 2**40}


def parse_bytes(text: str) -> float:
    """``"2GiB"`` -> ``2147483648.0``; plain numbers are bytes."""
    m = re.fullmatch(r"\s*([0-9.eE+]+)\s*([A-Za-z]*)\s*", str(text))
    unit = m.group(2).lower() if m else None
    if m is None or unit not in _UNITS:
        raise ParameterError(f"CONTBAND_MEMORY_LIMIT must be a size such as 4GiB or 4e9, "
                             f"got {text!r}")
    try:
        return float(m.group(1)) * _UNITS[unit]
    except ValueError:
        raise ParameterError(f"CONTBAND_MEMORY_LIMIT must be a size such as 4GiB or 4e9, "
                             f"got {text!r}") from None


def _meminfo_available() -> float | None:
    try:
        with open("/proc/meminfo") as f:
            for line in f:
                if line.startswith("MemAvailable:"):
                    return float(line.split()[1]) * 1024.0
    except OSError:
        pass
    try:
        return float(os.sysconf("SC_AVPHYS_PAGES") * os.sysconf("SC_PAGE_SIZE"))
    except (ValueError, OSError, AttributeError):
        return None


def _cgroup_available() -> float | None:
    try:
        with open("/sys/fs/cgroup/memory.max") as f:
            limit = f.read().strip()
        if limit == "max":
            return None
        with open("/sys/fs/cgroup/memory.current") as f:
            used = float(f.read().strip())
        return max(float(limit) - used, 0.0)
    except (OSError, ValueError):
        return None


def available_memory() -> float:
    """Bytes of memory a run may use now (see the module docstring); ``inf`` if unknown."""
    values = [v for v in (_meminfo_available(), _cgroup_available()) if v is not None]
    env = os.environ.get("CONTBAND_MEMORY_LIMIT")
    if env:
        values.append(parse_bytes(env))
    return min(values) if values else float("inf")


def format_bytes(n: float) -> str:
    """``80e9`` -> ``"74.5 GiB"`` (binary units, three significant digits)."""
    n = float(n)
    for unit in ("B", "KiB", "MiB", "GiB", "TiB", "PiB"):
        if abs(n) < 1024.0 or unit == "PiB":
            return f"{n:.3g} {unit}" if unit != "B" else f"{n:.0f} B"
        n /= 1024.0
    return f"{n:.3g} PiB"  # pragma: no cover


def require_memory(estimate: float, what: str) -> None:
    """Raise :class:`ResourceError` if ``estimate`` bytes exceed :func:`available_memory`.

    ``what`` names the request, e.g. ``"model 'string' (n_elements = 100000)"``.
    """
    if estimate < 2**20:  # small requests (most models): no need to ask the system
        return
    available = available_memory()
    if estimate > available:
        raise ResourceError(
            f"{what} needs about {format_bytes(estimate)} of memory; this machine has "
            f"{format_bytes(available)} available (reduce the size of the request)")
