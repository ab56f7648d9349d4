"""``python -m arm5_pin``: the same as the ``arm5`` console script."""

import sys

from .cli import main

sys.exit(main())
