"""Stopping cleanly on Ctrl-C (SIGINT) and SIGTERM.

The CLI runs its command under :func:`handle_signals`: both signals raise
:class:`~aogpu.errors.Interrupted` (a ``KeyboardInterrupt`` carrying the signal number) in the
main thread, so every ``finally`` on the way runs (the atomic writer removes its temporaries,
GL contexts are released) and ``main()`` prints ``aogpu: interrupted`` and returns
``128 + signum`` (130, 143). A second signal while that cleanup runs is ignored, so the
cleanup is not cut short; SIGKILL still can be, which is why the atomic writer also removes
stale temporaries (:mod:`aogpu.atomic`).

:func:`deferred` holds both signals over a few statements that must not be split (create a
temporary file and record it; rename finished temporaries onto their targets) and delivers a
signal that came meanwhile right after, to whichever handler was installed before.

A batch that wants to name what it did not finish catches ``KeyboardInterrupt`` and raises
``interrupted(exc, not_done=[...])``; the CLI's line then lists them.
"""

from __future__ import annotations

import os
import signal
import threading
import time
from contextlib import contextmanager
from typing import Iterator, Sequence

from .errors import Interrupted

_SIGNALS = (signal.SIGINT, signal.SIGTERM)

#: test hook: ``AOGPU_TEST_PAUSE_AT=load|bake|write`` makes the process stop there once
PAUSE_ENV = "AOGPU_TEST_PAUSE_AT"
#: test hook: the file written (atomically) when the process has paused
MARKER_ENV = "AOGPU_TEST_PAUSE_MARKER"
#: test hook: how long a pause lasts before the process goes on (default 60 s)
PAUSE_SECONDS_ENV = "AOGPU_TEST_PAUSE_SECONDS"
_paused: set[str] = set()


def _in_main_thread() -> bool:
    # signal.signal() works only there, and Python runs handlers only there.
    return threading.current_thread() is threading.main_thread()


def _ours_to_replace(handler) -> bool:
    """Only the defaults are replaced: an ignored signal (``nohup``, SIG_IGN inherited) stays
    ignored, and a handler an embedding program installed stays its own."""
    return handler in (signal.SIG_DFL, signal.default_int_handler)


@contextmanager
def handle_signals() -> Iterator[None]:
    """Turn SIGINT and SIGTERM into :class:`Interrupted` for the block; restore the handlers after.

    The first signal raises; later ones are ignored while the cleanup it started runs. Outside
    the main thread this does nothing.
    """
    if not _in_main_thread():
        yield
        return
    fired = False

    def handler(signum: int, frame) -> None:
        nonlocal fired
        if fired:  # already stopping: let the cleanup finish
            return
        fired = True
        raise Interrupted(signum)

    saved = {}
    try:
        for sig in _SIGNALS:
            old = signal.getsignal(sig)
            if _ours_to_replace(old):
                saved[sig] = old
                signal.signal(sig, handler)
        yield
    finally:
        for sig, old in saved.items():
            signal.signal(sig, old)


@contextmanager
def deferred() -> Iterator[None]:
    """Hold SIGINT and SIGTERM over the block; a signal that came meanwhile is delivered after it.

    Works with or without :func:`handle_signals` (then the default handler acts after the
    block: KeyboardInterrupt, or SIGTERM's termination). Outside the main thread this does
    nothing. Keep the block short: it cannot be interrupted.
    """
    if not _in_main_thread():
        yield
        return
    pending: list[int] = []

    def hold(signum: int, frame) -> None:
        pending.append(signum)

    saved = {}
    try:
        for sig in _SIGNALS:
            old = signal.getsignal(sig)
            if old is None or old == signal.SIG_IGN:  # None: set outside Python, cannot be restored
                continue
            saved[sig] = old
            signal.signal(sig, hold)
        yield
    finally:
        for sig, old in saved.items():
            signal.signal(sig, old)
        if pending:
            signal.raise_signal(pending[0])


def interrupted(exc: KeyboardInterrupt, not_done: Sequence[str]) -> Interrupted:
    """``exc`` as an :class:`Interrupted` naming the inputs not done (a plain
    ``KeyboardInterrupt`` counts as SIGINT): ``raise interrupted(exc, names) from None``."""
    return Interrupted(getattr(exc, "signum", signal.SIGINT), tuple(str(n) for n in not_done))


def exit_code(exc: KeyboardInterrupt) -> int:
    """The shell's convention for a process stopped by a signal: 128 + its number."""
    return 128 + int(getattr(exc, "signum", signal.SIGINT))


def stderr_line(exc: KeyboardInterrupt) -> str:
    """The CLI's one stderr line for an interruption."""
    not_done = getattr(exc, "not_done", ())
    return "aogpu: interrupted" + (f"; not done: {', '.join(not_done)}" if not_done else "")


def test_pause(stage: str) -> None:
    """Test hook, a no-op unless ``$AOGPU_TEST_PAUSE_AT`` names ``stage``.

    Then, the first time the process reaches ``stage`` (``load``: before the mesh is read;
    ``bake``: mesh loaded, GL context made; ``write``: the output's temporary file is complete
    and not yet renamed), it writes ``$AOGPU_TEST_PAUSE_MARKER`` (``PID STAGE``) and waits up
    to ``$AOGPU_TEST_PAUSE_SECONDS`` (default 60) for a signal before going on. Tests wait
    for the marker, then signal: deterministic, no sleeps guessing how far the process got.
    """
    if os.environ.get(PAUSE_ENV) != stage or stage in _paused:
        return
    _paused.add(stage)
    marker = os.environ.get(MARKER_ENV)
    if marker:
        part = f"{marker}.part"
        with open(part, "w", encoding="utf-8") as f:
            f.write(f"{os.getpid()} {stage}\n")
        os.replace(part, marker)  # the test never sees a half-written marker
    deadline = time.monotonic() + float(os.environ.get(PAUSE_SECONDS_ENV, "60"))
    while time.monotonic() < deadline:
        time.sleep(0.05)  # a signal's handler runs (and raises) between these
