"""``python -m grains``: the command line."""

import sys

from grains.cli import main

sys.exit(main())
