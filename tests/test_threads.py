"""bvlos.threads: warnings recorded per thread, numba's parallel kernels one at a time, and the switch interval."""

from __future__ import annotations

import math
import os
import subprocess
import sys
import textwrap
import threading
import warnings

from bvlos.threads import SHORT_SWITCH_INTERVAL_S, recorded_warnings, short_switch_interval


def test_a_thread_records_its_own_warnings_only():
    """While thread A records, thread B's warning is shown (to the process's recorder here), not put in A's list;
    with warnings.catch_warnings(record=True) in A, B's would land in A's list."""
    a_in, b_done = threading.Event(), threading.Event()
    got: dict[str, list[str]] = {}

    def a() -> None:
        with recorded_warnings() as caught:
            a_in.set()
            b_done.wait()
            warnings.warn("from a", UserWarning, stacklevel=1)
            warnings.warn("from a", UserWarning, stacklevel=1)  # every one: the filter is "always"
        got["a"] = [str(w.message) for w in caught]

    def b() -> None:
        a_in.wait()
        warnings.warn("from b", RuntimeWarning, stacklevel=1)
        b_done.set()

    with warnings.catch_warnings(record=True) as shown:
        warnings.simplefilter("always")
        threads = [threading.Thread(target=a), threading.Thread(target=b)]
        for t in threads:
            t.start()
        for t in threads:
            t.join()
    assert got["a"] == ["from a", "from a"]
    assert [str(w.message) for w in shown] == ["from b"]


def test_two_threads_recording_do_not_mix():
    """Two threads recording at once (the second waits for the first): each list holds its own warnings, none leaks
    to the process, and the process's showwarning and filters are restored."""
    before_show, before_filters = warnings.showwarning, list(warnings.filters)
    start = threading.Barrier(2)
    got: dict[str, list[str]] = {}

    def record(name: str) -> None:
        start.wait()
        with recorded_warnings() as caught:
            for k in range(20):
                warnings.warn(f"{name} {k}", UserWarning, stacklevel=1)
        got[name] = [str(w.message) for w in caught]

    with warnings.catch_warnings(record=True) as shown:
        warnings.simplefilter("always")
        threads = [threading.Thread(target=record, args=(n,)) for n in ("x", "y")]
        for t in threads:
            t.start()
        for t in threads:
            t.join()
    assert got == {n: [f"{n} {k}" for k in range(20)] for n in ("x", "y")}
    assert shown == []
    assert warnings.showwarning is before_show and warnings.filters == before_filters


def test_parallel_kernels_from_two_threads_do_not_abort():
    """numba's workqueue layer aborts the process when two threads run parallel kernels at once ("Concurrent access
    has been detected": without the lock this child aborted at once); bvlos' wrappers hold PARALLEL_KERNELS, so two
    threads calling them in a loop finish (in a child process, so that an abort fails this test instead of ending
    the test run)."""
    script = textwrap.dedent(
        """
        import threading
        import numpy as np
        from bvlos.model.link import visible_links

        free = np.ones((6, 60, 60), dtype=bool)
        cols, rows = np.arange(0, 60, 6), np.arange(0, 60, 6)

        def work():
            for _ in range(40):
                indptr, tower, link = visible_links(free, cols, rows, 10.0)
                assert indptr[-1] == tower.size

        visible_links(free, cols, rows, 10.0)  # compiled (or loaded) before the threads start
        threads = [threading.Thread(target=work) for _ in range(2)]
        for t in threads:
            t.start()
        for t in threads:
            t.join()
        print("done")
        """
    )
    env = {**os.environ, "NUMBA_THREADING_LAYER": "workqueue"}  # the layer that aborts (omp and tbb do not)
    run = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, check=False, env=env)
    assert run.returncode == 0 and run.stdout.strip() == "done", run.stderr[-2000:]


def test_the_switch_interval_is_short_inside_and_restored_after_the_last_block():
    """Two threads inside at once: the interval stays short until the second leaves, then is what it was."""
    before = sys.getswitchinterval()
    first_in, second_in, first_out = threading.Event(), threading.Event(), threading.Event()
    seen: dict[str, float] = {}

    def first() -> None:
        with short_switch_interval(0.0003):
            first_in.set()
            second_in.wait()
        seen["first left"] = sys.getswitchinterval()
        first_out.set()

    def second() -> None:
        first_in.wait()
        with short_switch_interval(0.0003):
            second_in.set()
            first_out.wait()
            seen["inside"] = sys.getswitchinterval()

    threads = [threading.Thread(target=first), threading.Thread(target=second)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert math.isclose(seen["inside"], 0.0003) and math.isclose(seen["first left"], 0.0003)
    assert sys.getswitchinterval() == before
    try:
        with short_switch_interval():
            assert math.isclose(sys.getswitchinterval(), SHORT_SWITCH_INTERVAL_S)
            raise KeyError("inside")
    except KeyError:
        pass
    assert sys.getswitchinterval() == before  # restored when the block raises
