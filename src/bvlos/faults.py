"""A test hook that stops the process at a named point: what the fault tests of the output folder use.

Nothing happens unless the environment asks for it through an explicit switch: ``BVLOS_TEST_FAULTS=1`` (only a test
sets it), then ``BVLOS_FAULT_AT=<point>`` and ``BVLOS_FAULT_SIGNAL=SIGINT|SIGTERM|SIGKILL`` (default SIGKILL). A
``BVLOS_FAULT_*`` variable left over in a user's shell, without the switch, is ignored. Points: the planning stages
(``stage:read``, ``stage:layers``, ``stage:towers``, ``stage:pairs``, ``stage:graph``, ``stage:search``,
``stage:fly``) and those of [`bvlos.export.outdir`][bvlos.export.outdir] (``writing``, ``before_swap``,
``between_renames``, ``after_swap``).
"""

from __future__ import annotations

import os
import signal

from bvlos.errors import InputError

FAULT_AT_ENV, FAULT_SIGNAL_ENV = "BVLOS_FAULT_AT", "BVLOS_FAULT_SIGNAL"
#: The switch that arms the hook: `fault_point` does nothing unless this variable is ``1``.
FAULT_SWITCH_ENV = "BVLOS_TEST_FAULTS"


def fault_point(name: str) -> None:
    """Send this process the signal ``$BVLOS_FAULT_SIGNAL`` (default SIGKILL) when ``$BVLOS_FAULT_AT`` is ``name``.

    A test hook: it does nothing unless ``$BVLOS_TEST_FAULTS`` is ``1`` and ``$BVLOS_FAULT_AT`` names this point.
    """
    if os.environ.get(FAULT_SWITCH_ENV) != "1" or os.environ.get(FAULT_AT_ENV) != name:
        return
    signame = os.environ.get(FAULT_SIGNAL_ENV, "SIGKILL")
    sig = getattr(signal, signame, None)
    if not isinstance(sig, signal.Signals):
        raise InputError(f"{FAULT_SIGNAL_ENV}={signame!r} is not a signal name; expected e.g. SIGINT, SIGTERM, SIGKILL")
    os.kill(os.getpid(), sig)
