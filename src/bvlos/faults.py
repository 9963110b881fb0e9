"""A test hook that stops the process at a named point: what the fault tests of the output folder use.

Nothing happens unless the environment asks for it: ``BVLOS_FAULT_AT=<point>`` and
``BVLOS_FAULT_SIGNAL=SIGINT|SIGTERM|SIGKILL`` (default SIGKILL). Points: the planning stages
(``stage:read``, ``stage:layers``, ``stage:towers``, ``stage:pairs``, ``stage:graph``, ``stage:search``,
``stage:fly``) and those of [`bvlos.export.outdir`][bvlos.export.outdir] (``writing``, ``before_swap``,
``between_renames``, ``after_swap``).
"""

from __future__ import annotations

import os
import signal

FAULT_AT_ENV, FAULT_SIGNAL_ENV = "BVLOS_FAULT_AT", "BVLOS_FAULT_SIGNAL"


def fault_point(name: str) -> None:
    """Send this process the signal ``$BVLOS_FAULT_SIGNAL`` (default SIGKILL) when ``$BVLOS_FAULT_AT`` is ``name``.

    A test hook: it does nothing unless the environment asks for it. ``name`` is one of `FAULT_POINTS`.
    """
    if os.environ.get(FAULT_AT_ENV) != name:
        return
    signame = os.environ.get(FAULT_SIGNAL_ENV, "SIGKILL")
    sig = getattr(signal, signame, None)
    if not isinstance(sig, signal.Signals):
        raise ValueError(f"{FAULT_SIGNAL_ENV}={signame!r} is not a signal name; expected e.g. SIGINT, SIGTERM, SIGKILL")
    os.kill(os.getpid(), sig)
