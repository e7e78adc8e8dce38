"""What wrote an archive: the root attributes ``contband_version``, ``created``, ``command``..."""

from __future__ import annotations

import datetime
import os
import platform
import socket
import sys
from collections.abc import Sequence
from typing import Any

from contband._version import __version__


def version() -> str:
    """The version of contband that writes (stored with every file and branch)."""
    return __version__


def now() -> str:
    """The current UTC time, ISO 8601 to the second."""
    return datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds")


def provenance(command: Sequence[str] | None = None) -> dict[str, Any]:
    """Root attributes saying what wrote the file: version, command line, date, host."""
    argv = list(sys.argv if command is None else command)
    if argv and os.path.basename(argv[0]) in ("contband", "__main__.py"):
        argv[0] = "contband"
    return {"contband_version": version(), "created": now(), "command": argv,
            "host": socket.gethostname(), "python": platform.python_version()}

