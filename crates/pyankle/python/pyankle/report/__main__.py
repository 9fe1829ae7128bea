"""``python -m pyankle.report OUTDIR``: see :mod:`pyankle.report`."""

import sys

from . import main

if __name__ == "__main__":  # not when a documentation tool imports the package's modules
    sys.exit(main())
