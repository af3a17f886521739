"""``python -m rtcore``: the command line (:mod:`rtcore.cli`)."""

import sys

from .cli import main

sys.exit(main())
