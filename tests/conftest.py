"""The whole suite's process state: SIGINT as a terminal gives it, and a guard that keeps it so.

A shell without job control starts a background job (``.ci/run > log &`` in a
script, ``nohup``) with SIGINT ignored, and a child inherits an ignored SIGINT
across exec: so did every pytest-xdist worker of such a run and every
``rtcore`` a test started, which then lost a Ctrl-C sent before its first
instruction (a fresh-clone CI run: ``test_ctrl_c_at_any_moment...`` at 0 s).
The shell cannot undo it (POSIX: a signal ignored on entry stays ignored), so
the suite does, once per process: SIGINT handled as Python does in a terminal
(exec resets a handled signal to the default, as a terminal's command gets it).

The guard: a test that leaves SIGINT's disposition other than it found it (its
Python handler, or the process's ignored or blocked mask, which C code can set
too) fails at teardown, named, instead of breaking a later test in the same worker.

The schedule (``make test``: xdist's ``--dist loadgroup --no-loadscope-reorder``):
the tests of a module that share a module- or class-scoped fixture (one Cycles
render, one subprocess over several scenes) are one work unit per fixture, so that one
worker builds it once; under worksteal a module cut between the two workers built
it twice. Units holding a ``slow`` test go first and the grouped ones next, so
that no long test starts last while the other worker idles.
"""

from __future__ import annotations

import signal
from pathlib import Path

import pytest


def _sigint_state() -> tuple:
    """(Python's SIGINT handler, ignored, blocked): the last two from the kernel (C code sets them too)."""
    masks = {}
    status = Path("/proc/self/status")
    if status.exists():
        for line in status.read_text().splitlines():
            key, _, value = line.partition(":")
            if key in ("SigIgn", "SigBlk"):
                masks[key] = bool(int(value, 16) >> (signal.SIGINT - 1) & 1)
    return signal.getsignal(signal.SIGINT), masks.get("SigIgn"), masks.get("SigBlk")


def _shared_fixtures(item) -> tuple[str, ...]:
    """The fixtures ``item`` uses that are wider than a test and narrower than the session (built once per module)."""
    info = getattr(item, "_fixtureinfo", None)
    defs = info.name2fixturedefs.items() if info is not None else ()
    return tuple(sorted(name for name, chain in defs if chain and chain[-1].scope in ("module", "class", "package")))


def pytest_collection_modifyitems(config, items):
    """Under xdist's loadgroup: one work unit per module and shared fixture, and the units in the order
    slow ones, grouped ones, the rest (the collection's order within each rank)."""
    if not (config.getoption("loadgroup", False) or config.getoption("dist", "no") == "loadgroup"):
        return
    units: dict[str, list] = {}
    for item in items:
        key = item.nodeid
        shared = _shared_fixtures(item)
        if shared:
            key = item.nodeid.split("::", 1)[0] + "::" + ",".join(shared)
            item.add_marker(pytest.mark.xdist_group(key))
        units.setdefault(key, []).append(item)

    def rank(unit: list) -> int:
        if any(item.get_closest_marker("slow") for item in unit):
            return 0
        return 1 if unit[0].get_closest_marker("xdist_group") else 2

    items[:] = [item for unit in sorted(units.values(), key=rank) for item in unit]


def pytest_configure(config):
    if signal.getsignal(signal.SIGINT) in (signal.SIG_IGN, None):
        signal.signal(signal.SIGINT, signal.default_int_handler)
    if hasattr(signal, "pthread_sigmask"):
        signal.pthread_sigmask(signal.SIG_UNBLOCK, {signal.SIGINT})


@pytest.fixture(autouse=True)
def _sigint_left_as_found():
    """Fail the test that changes SIGINT's disposition and does not restore it."""
    before = _sigint_state()
    yield
    after = _sigint_state()
    if after != before:
        signal.signal(signal.SIGINT, before[0] if before[0] is not None else signal.default_int_handler)
        if hasattr(signal, "pthread_sigmask") and not before[2]:
            signal.pthread_sigmask(signal.SIG_UNBLOCK, {signal.SIGINT})
        pytest.fail(f"the test left SIGINT changed (handler, ignored, blocked): {before} -> {after}", pytrace=False)
