"""``python -m arm5_pin.cli``: the same as the ``arm5`` console script."""

import sys

from . import main

sys.exit(main())
