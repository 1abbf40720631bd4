"""The cores this process may run on: what the local sweeps and the threaded maps use."""

from __future__ import annotations

import os


def local_cores() -> int:
    """The cores this process may run on."""
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # not on Linux
        return os.cpu_count() or 1
