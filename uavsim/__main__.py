"""``python -m uavsim``: the same as the ``uavsim`` console script."""

import sys

from uavsim.cli.main import main

sys.exit(main())
