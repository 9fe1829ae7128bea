"""``python -m pyankle.report OUTDIR``: see :mod:`pyankle.report`."""

import sys

from . import main

sys.exit(main())
