"""``python -m femcell``: the command line (see :mod:`femcell.cli`)."""

import sys

from femcell.cli import main

if __name__ == "__main__":  # mpi4py.futures workers import this file under another name
    sys.exit(main())
