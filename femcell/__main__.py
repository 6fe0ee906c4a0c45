"""``python -m femcell``: the command line (see :mod:`femcell.cli`)."""

import sys

try:
    from femcell.cli import main
except KeyboardInterrupt:  # Ctrl-C while Python imports: one line, not a traceback
    print("femcell: interrupted (SIGINT)", file=sys.stderr)
    sys.exit(130)

if __name__ == "__main__":  # mpi4py.futures workers import this file under another name
    sys.exit(main())
