"""``python -m contband_cli``: the ``contband`` command (quiet Ctrl-C during start-up)."""

import sys

from contband_cli import main

sys.exit(main())
