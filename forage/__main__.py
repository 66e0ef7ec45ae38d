"""python -m forage: the forage command."""

import sys

from forage.cli import main

sys.exit(main())
