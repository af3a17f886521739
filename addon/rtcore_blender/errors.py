"""The one failure the exporter turns into a report line (bpy-free).

An object rtcore cannot trace for a reason the user can act on (a flat mesh
forced to a box, quadric coefficients with no surface, vertex positions that
are not numbers) raises :class:`ExportSkip`; the exporter catches exactly that
and writes ``name: skipped: reason``. Any other exception is a bug and
propagates with its traceback.
"""


class ExportSkip(ValueError):
    """An object left out of the export, with the one-line reason the report shows."""

    def __init__(self, reason: str):
        super().__init__(reason)
        self.reason = reason
