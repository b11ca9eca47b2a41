"""``python -m mappohr.cli`` runs the command line."""

import sys

from . import main

sys.exit(main())
