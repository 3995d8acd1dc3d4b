"""``python -m pinhop`` runs the command line."""

import sys

from pinhop.cli import main

sys.exit(main())
