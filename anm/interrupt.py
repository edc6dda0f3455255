"""Stopping a long run cleanly: SIGINT (Ctrl-C), SIGTERM (a batch scheduler, ``timeout``) and
SIGHUP (a closed terminal) alike.

Inside :func:`stop_on_signals` the first of these signals does not interrupt anything: it is
recorded, a line on stderr says so, and the running continuation stops at its next step
boundary (:func:`anm.continuation` asks :func:`requested` after every step), so every finished
step is kept bit for bit and written.  A second signal raises :class:`KeyboardInterrupt` at
once (the step under way is abandoned; the finished ones are still kept).

Outside it (a user's own script, a notebook) nothing changes: Ctrl-C raises KeyboardInterrupt
as usual and the continuation keeps the steps done so far; SIGTERM keeps its default action.
Handlers can only be installed in the main thread: elsewhere the context does nothing.  A signal
that the parent process set to be ignored (``nohup`` ignores SIGHUP) stays ignored.
"""

from __future__ import annotations

import contextlib
import signal
import sys
import threading

#: the signals that ask a run to stop (those the platform has)
SIGNALS = tuple(getattr(signal, name) for name in ("SIGINT", "SIGTERM", "SIGHUP")
                if hasattr(signal, name))

_received: list[int] = []
_at_boundary = True


def requested() -> str | None:
    """The name of the first stop signal received inside :func:`stop_on_signals` (None if none:
    go on)."""
    return signal.Signals(_received[0]).name if _received else None


def exit_code() -> int:
    """The shell's exit code of the signal received (128 + its number; 130 for SIGINT)."""
    return 128 + (_received[0] if _received else signal.SIGINT)


def _handler(signum, frame):
    _received.append(signum)
    name = signal.Signals(signum).name
    if len(_received) == 1 and _at_boundary:
        print(f"\nanm: {name} received: stopping at the next step boundary, the finished steps "
              "are kept (send it again to stop at once)", file=sys.stderr, flush=True)
        return
    raise KeyboardInterrupt(f"{name} received a second time")


@contextlib.contextmanager
def stop_on_signals(at_boundary: bool = True):
    """Within: a stop signal asks the run to stop at the next step boundary (see the module);
    with `at_boundary` False (work without step boundaries) every stop signal raises
    KeyboardInterrupt at once, as Ctrl-C does."""
    global _at_boundary
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    # a signal ignored by the parent stays ignored (nohup, a background job's SIGINT)
    previous = {s: h for s in SIGNALS if (h := signal.getsignal(s)) is not signal.SIG_IGN}
    _received.clear()
    _at_boundary = at_boundary
    for s in previous:
        signal.signal(s, _handler)
    try:
        yield
    finally:
        for s, h in previous.items():
            signal.signal(s, h)
