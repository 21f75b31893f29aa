"""``python -m fwctl`` runs the command line."""

import sys

from fwctl.cli import main

sys.exit(main())
