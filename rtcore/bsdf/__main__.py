"""``python -m rtcore.bsdf [TABLE ...]``: integrate the albedo tables again (all by default;
:func:`rtcore.bsdf.tables.write`)."""

import sys

from .tables import SIZES, write

print(write(tuple(sys.argv[1:]) or tuple(SIZES)))
