"""``python -m powertrain_sim.cli``, as when cli was one module."""

import sys

from . import main

sys.exit(main())
