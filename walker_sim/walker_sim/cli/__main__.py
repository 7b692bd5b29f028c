"""``python -m walker_sim.cli``: the `cpgwalk` command line."""

import sys

from walker_sim.cli.main import main

sys.exit(main())
