"""What lets the threads of one process plan side by side: one numba parallel kernel at a time, and a stage's
warnings recorded for its own thread.

- [`PARALLEL_KERNELS`][bvlos.threads.PARALLEL_KERNELS]: numba's ``workqueue`` threading layer (where neither OpenMP
  nor TBB is found) aborts the process when two threads launch ``parallel=True`` kernels at the same time; every
  call of such a kernel holds this lock (the serial kernels, the searches among them, release the GIL and run side
  by side). A Dask worker with several threads, or a region's searches beside its stage builds, may call them at
  once.
- [`recorded_warnings`][bvlos.threads.recorded_warnings]: what ``warnings.catch_warnings(record=True)`` does, for the
  calling thread only, so that a warning another thread emits meanwhile (a region's search,
  [`bvlos.workflow.corridor`][bvlos.workflow.corridor]) is shown, not stored with the stage being built.
- [`short_switch_interval`][bvlos.threads.short_switch_interval]: the interpreter's switch interval shortened while
  a thread that takes the GIL for many short steps (the layer writer of
  [`write_outputs`][bvlos.export.outputs.write_outputs]) runs beside one that runs Python.

Python's warning filters are one per process (before Python 3.14): code that enters ``warnings.catch_warnings`` on
two threads at once (rasterio does, in every ``rasterize``) can restore the other's filters. So a region builds its
stages on one thread and runs only its searches (compiled code and numpy) on others.
"""

from __future__ import annotations

import sys
import threading
import warnings
from collections.abc import Iterator
from contextlib import contextmanager
from typing import Any

#: Held by every call of a numba ``parallel=True`` kernel (module docstring); re-entrant.
PARALLEL_KERNELS = threading.RLock()

_RECORDING = threading.RLock()

#: The switch interval of [`short_switch_interval`][bvlos.threads.short_switch_interval], seconds (CPython's default
#: is 0.005).
SHORT_SWITCH_INTERVAL_S = 0.0005

_SWITCH = threading.Lock()
_switch_state = {"depth": 0, "saved": 0.005}


@contextmanager
def short_switch_interval(seconds: float = SHORT_SWITCH_INTERVAL_S) -> Iterator[None]:
    """Run the block with the interpreter's switch interval (``sys.setswitchinterval``) at ``seconds``, and restore
    it when the last such block in the process ends (blocks on several threads nest).

    A thread waiting for the GIL gets it only once the thread holding it has run Python for the switch interval. A
    thread that takes the GIL for many short steps between calls that release it (the layer writer: a numpy copy,
    then a GDAL write, per tile and layer) waits that long at each step while another thread runs Python: the ten
    benchmark missions' layers took 19.2 s alone and 49.4 s beside a busy Python thread at CPython's 5 ms, 24.3 s at
    0.5 ms (docs/outputs.md#write-speed).
    """
    with _SWITCH:
        if _switch_state["depth"] == 0:
            _switch_state["saved"] = sys.getswitchinterval()
            sys.setswitchinterval(seconds)
        _switch_state["depth"] += 1
    try:
        yield
    finally:
        with _SWITCH:
            _switch_state["depth"] -= 1
            if _switch_state["depth"] == 0:
                sys.setswitchinterval(_switch_state["saved"])


@contextmanager
def recorded_warnings() -> Iterator[list[warnings.WarningMessage]]:
    """The warnings the calling thread emits inside the block, every one (the filter is ``always``), none shown.

    One thread records at a time (the others wait at the block, re-entrant within a thread); while it does, the
    warnings other threads emit are shown as the process shows them, unrecorded (without the filters, which are
    ``always`` for the block).
    """
    with _RECORDING, warnings.catch_warnings():
        owner = threading.get_ident()
        shown = warnings.showwarning
        caught: list[warnings.WarningMessage] = []

        def show(message: Any, category: Any, filename: str, lineno: int, file: Any = None, line: Any = None) -> None:
            if threading.get_ident() == owner:
                caught.append(warnings.WarningMessage(message, category, filename, lineno, file, line))
            else:
                shown(message, category, filename, lineno, file, line)

        warnings.simplefilter("always")
        warnings.showwarning = show
        yield caught
