"""``python -m pru_upr.cli``: the same as the ``pru-upr`` command."""

import sys

from pru_upr.cli import main

sys.exit(main())
