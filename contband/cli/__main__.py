"""``python -m contband.cli``: the same as the ``contband`` command."""

import sys

from contband.cli import main

sys.exit(main())
