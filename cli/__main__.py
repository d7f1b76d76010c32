"""``python -m kinexplore.cli``: the ``kinexplore`` console script."""

import sys

from . import main

sys.exit(main())
