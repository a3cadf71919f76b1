"""``python -m twing_sim.cli``: the ``twing-sim`` command."""

import sys

from twing_sim.cli import main

sys.exit(main())
