"""SIGINT and SIGTERM stop a process without the handler touching a lock.

A handler that set a ``threading.Event`` itself deadlocked the process when
the signal landed while the main thread held the event's lock inside
``event.wait`` (a service that did not stop at shutdown, now and then). Here a
child polls the event as fast as it can, the worst case for that race, and
takes 100 SIGTERMs from this process at random moments; each must end its
wait. (The old handler hung this child within the 100, in every trial.)
"""

from __future__ import annotations

import random
import select
import signal
import subprocess
import sys
import textwrap
import threading
import time

from services.common.health import stop_on_signals, wait_for_shutdown

ROUNDS = 100

CHILD = textwrap.dedent(
    f"""
    import threading
    from services.common.health import stop_on_signals
    for _ in range({ROUNDS}):
        event, received = threading.Event(), []
        with stop_on_signals(event, received):
            print("ready", flush=True)
            while not event.wait(0.00001):
                pass
        assert received == ["SIGTERM"], received
    print("all stopped", flush=True)
    """
)


def _line(proc: subprocess.Popen[str], timeout: float = 10.0) -> str:
    assert proc.stdout is not None
    ready, _, _ = select.select([proc.stdout], [], [], timeout)
    assert ready, "the child hung: a stop signal did not end its wait"
    return proc.stdout.readline()


def test_a_stop_signal_never_deadlocks_the_wait() -> None:
    proc = subprocess.Popen(
        [sys.executable, "-c", CHILD], stdout=subprocess.PIPE, text=True
    )
    rng = random.Random(1)
    try:
        for _ in range(ROUNDS):
            assert _line(proc) == "ready\n"
            time.sleep(rng.uniform(0.0, 0.003))
            proc.send_signal(signal.SIGTERM)
        assert _line(proc) == "all stopped\n"
        assert proc.wait(10) == 0
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()


def test_the_old_handlers_come_back_and_a_set_event_still_ends_the_wait() -> None:
    before = signal.getsignal(signal.SIGTERM)
    event = threading.Event()
    threading.Timer(0.05, event.set).start()
    assert wait_for_shutdown(event) == "stop"
    assert signal.getsignal(signal.SIGTERM) is before
    with stop_on_signals(threading.Event(), []):
        assert signal.getsignal(signal.SIGTERM) is not before
    assert signal.getsignal(signal.SIGTERM) is before
