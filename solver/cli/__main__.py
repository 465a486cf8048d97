"""`python -m solver.cli`: the `defmove` command."""

import sys

from solver.cli.main import main

sys.exit(main())
