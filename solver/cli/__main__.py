"""`python -m solver.cli`: the `defmove` command (importing solver.cli.main installs its signal
handling first)."""

import sys

from solver.cli.main import main

sys.exit(main())
