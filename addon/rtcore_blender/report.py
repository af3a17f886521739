"""The export report: what the exporter skipped, converted or approximated (bpy-free).

One entry per object (or material, or world) with the reason, so the user
sees in the Render Properties panel, in ``RenderEngine.report`` and in a
headless run's output exactly what rtcore left out.
"""

from __future__ import annotations

from dataclasses import dataclass, field

#: What happened to the object: left out, traced as its evaluated mesh instead
#: of what was asked, or traced with something simplified.
ACTIONS = ("skipped", "mesh", "approximated")


@dataclass
class ReportEntry:
    name: str
    action: str
    reason: str

    def line(self) -> str:
        return f"{self.name}: {self.action}: {self.reason}"


@dataclass
class ExportReport:
    """Entries of one export, plus counts of what went out."""

    entries: list[ReportEntry] = field(default_factory=list)
    counts: dict[str, int] = field(default_factory=dict)

    def add(self, name: str, action: str, reason: str) -> None:
        if action not in ACTIONS:
            raise ValueError(f"report action {action!r}: expected one of {', '.join(ACTIONS)}")
        entry = ReportEntry(name, action, reason)
        if entry not in self.entries:
            self.entries.append(entry)

    def count(self, what: str, n: int = 1) -> None:
        self.counts[what] = self.counts.get(what, 0) + n

    @property
    def skipped(self) -> list[ReportEntry]:
        return [e for e in self.entries if e.action == "skipped"]

    def reasons(self) -> dict[str, str]:
        """Skipped object name -> reason."""
        return {e.name: e.reason for e in self.skipped}

    def summary(self) -> str:
        parts = ", ".join(f"{n} {what}" for what, n in sorted(self.counts.items())) or "nothing"
        tail = f"; {len(self.skipped)} skipped" if self.skipped else ""
        notes = len(self.entries) - len(self.skipped)
        tail += f"; {notes} note{'s' * (notes != 1)}" if notes else ""
        return f"rtcore export: {parts}{tail}"

    def lines(self) -> list[str]:
        return [self.summary()] + [e.line() for e in self.entries]

    def __str__(self) -> str:
        return "\n".join(self.lines())
