"""``python -m hpcevap``: the ``hpcevap`` console script (``hpcevap.cli:main``)."""

import sys

from hpcevap.cli import main

sys.exit(main())
