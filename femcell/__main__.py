"""``python -m femcell``: the command line (see :mod:`femcell.cli`)."""

import sys

from .cli import main

sys.exit(main())
