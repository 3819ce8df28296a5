"""One signal handler for every command: SIGINT and SIGTERM end the work cleanly.

Python turns SIGINT into :class:`KeyboardInterrupt`, but SIGTERM (and SIGHUP) end
the process at once, without running a single ``finally``: temporary files stay,
worker processes are orphaned. :func:`signal_handlers` makes every one of them an
exception raised in the main thread (:class:`Terminated`, a kind of
:class:`KeyboardInterrupt`), so the cleanup of the atomic writers
(:mod:`coverage_opt.files`), of the sweep's cluster and of the solvers runs the same
way for all of them; the command line then exits with ``128 + signal`` (130 for
SIGINT, 143 for SIGTERM, 129 for SIGHUP).

The first signal raises; a second one while the work unwinds is noted and ignored,
so that it cannot cut the cleanup short; a third ends the process at once (the
default action), for a cleanup that hangs.

Back-ends that run long in native code (the CP-SAT search) do not return to Python
until they stop; :func:`call_interruptibly` runs them in a thread, and on a signal
asks them to stop and raises.
"""

from __future__ import annotations

import contextlib
import os
import signal
import threading
from collections.abc import Callable, Iterator
from typing import Any, TypeVar

__all__ = ["Terminated", "signal_handlers", "exit_status", "call_interruptibly",
           "HANDLED_SIGNALS", "deferred_signals", "received"]

T = TypeVar("T")

#: The signals :func:`signal_handlers` turns into exceptions.
HANDLED_SIGNALS = tuple(s for s in (getattr(signal, "SIGINT", None),
                                    getattr(signal, "SIGTERM", None),
                                    getattr(signal, "SIGHUP", None)) if s is not None)
#: A third signal while unwinding ends the process at once.
_FORCE_AFTER = 3


class Terminated(KeyboardInterrupt):
    """Raised in the main thread when the process receives SIGTERM or SIGHUP.

    A :class:`KeyboardInterrupt`, so every cleanup written for Ctrl-C runs for it too.

    Parameters
    ----------
    signum : int
        The signal received; kept as ``self.signum``.
    """

    def __init__(self, signum: int) -> None:
        self.signum = int(signum)
        super().__init__(f"terminated by {signal.Signals(signum).name}")


_state: dict[str, Any] = {"count": 0, "first": None, "defer": 0, "pending": None}


def _exception(signum: int) -> KeyboardInterrupt:
    return KeyboardInterrupt() if signum == signal.SIGINT else Terminated(signum)


def _handler(signum: int, frame: object) -> None:
    _state["count"] += 1
    if _state["first"] is None:
        _state["first"] = signum
    if _state["count"] == 1:
        if _state["defer"] > 0:  # inside deferred_signals: raised when it ends
            _state["pending"] = signum
            return
        raise _exception(signum)
    if _state["count"] >= _FORCE_AFTER:  # the cleanup hangs: the default action now
        signal.signal(signum, signal.SIG_DFL)
        os.kill(os.getpid(), signum)


def exit_status(exc: BaseException) -> int:
    """The exit status of a command ended by ``exc``: ``128 + signal``.

    Parameters
    ----------
    exc : BaseException
        A :class:`KeyboardInterrupt` (SIGINT, 130) or a :class:`Terminated` (its
        signal's number plus 128: 143 for SIGTERM).

    Returns
    -------
    int
        130, 143, 129, ...

    Examples
    --------
    >>> exit_status(KeyboardInterrupt()), exit_status(Terminated(signal.SIGTERM))
    (130, 143)
    """
    if isinstance(exc, Terminated):
        return 128 + exc.signum
    return 128 + int(signal.SIGINT)


def signal_name(exc: BaseException) -> str:
    """How the one-line message says what ended the command.

    Parameters
    ----------
    exc : BaseException
        As in :func:`exit_status`.

    Returns
    -------
    str
        ``"interrupted (SIGINT)"`` or ``"terminated (SIGTERM)"``.
    """
    if isinstance(exc, Terminated):
        return f"terminated ({signal.Signals(exc.signum).name})"
    return "interrupted (SIGINT)"


def received() -> KeyboardInterrupt | None:
    """The exception of the first signal handled in the current :func:`signal_handlers`
    block, or None when none arrived.

    A signal that lands inside a library's own cleanup (a ZIP file's close, NumPy's
    reader) can come out as another error; a command that fails after a signal
    arrived reports the signal instead (:func:`coverage_opt.cli.main`).

    Returns
    -------
    KeyboardInterrupt or None
        :class:`KeyboardInterrupt` for SIGINT, :class:`Terminated` for the others.
    """
    first = _state["first"]
    return None if first is None else _exception(int(first))


@contextlib.contextmanager
def signal_handlers() -> Iterator[None]:
    """Turn SIGINT, SIGTERM and SIGHUP into exceptions inside the block.

    Outside the main thread (where Python cannot set handlers) the block runs
    unchanged. The handlers in place before are put back after it.

    Yields
    ------
    None
        The block runs with the handlers of this module.
    """
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    old = {}
    _state.update(count=0, first=None, defer=0, pending=None)
    for s in HANDLED_SIGNALS:
        try:
            old[s] = signal.signal(s, _handler)
        except (OSError, ValueError):  # pragma: no cover - an exotic platform
            pass
    try:
        yield
    finally:
        for s, h in old.items():
            with contextlib.suppress(OSError, ValueError, TypeError):
                signal.signal(s, h)


@contextlib.contextmanager
def deferred_signals() -> Iterator[None]:
    """Hold the handled signals back while the block runs (cleanup that must finish).

    A signal that arrives meanwhile (in any thread) is held and raises right after
    the block, unless the block raises itself.

    Yields
    ------
    None
        The block runs with the signals blocked in this thread and the handler of
        :func:`signal_handlers` holding them back.
    """
    mask = getattr(signal, "pthread_sigmask", None)
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    old = mask(signal.SIG_BLOCK, HANDLED_SIGNALS) if mask is not None else None
    _state["defer"] += 1
    raised = True
    try:
        yield
        raised = False
    finally:
        _state["defer"] -= 1
        if old is not None and mask is not None:
            mask(signal.SIG_SETMASK, old)  # a signal blocked meanwhile is handled here
        if _state["defer"] == 0 and _state["pending"] is not None:
            # held for this block: raised now, or, when the block raises itself, dropped
            # (received() still names it) rather than left to end a later block
            signum, _state["pending"] = _state["pending"], None
            if not raised:
                raise _exception(signum)


def call_interruptibly(fn: Callable[[], T], stop: Callable[[], object]) -> T:
    """``fn()`` run in a thread so that a signal can stop it: then ``stop()`` and raise.

    For native back-ends that hold the main thread for the whole search; ``stop``
    must be safe to call from another thread (CP-SAT's ``StopSearch``).

    Parameters
    ----------
    fn : callable
        The work, without arguments.
    stop : callable
        Asks ``fn`` to return soon.

    Returns
    -------
    object
        What ``fn`` returns.

    Raises
    ------
    KeyboardInterrupt
        When a signal arrived meanwhile (after ``fn`` returned); or what ``fn`` raises.

    Examples
    --------
    >>> call_interruptibly(lambda: 2 + 3, lambda: None)
    5
    """
    if threading.current_thread() is not threading.main_thread():
        return fn()
    box: dict[str, Any] = {}

    def run() -> None:
        """Call ``fn`` and keep its result or its exception."""
        # the signals go to the main thread only: the back-end's threads (started from
        # this one, with its mask) never see them (CP-SAT aborted on a signal there)
        mask = getattr(signal, "pthread_sigmask", None)
        if mask is not None:
            mask(signal.SIG_BLOCK, HANDLED_SIGNALS)
        try:
            box["value"] = fn()
        except BaseException as exc:  # noqa: BLE001 - handed to the main thread
            box["error"] = exc

    t = threading.Thread(target=run, name="coverage-opt-solve", daemon=True)
    t.start()
    try:
        while t.is_alive():
            t.join(0.25)
    except BaseException:
        stop()
        while t.is_alive():
            with contextlib.suppress(BaseException):
                t.join()
        _thread_gone(t)
        raise
    _thread_gone(t)
    if "error" in box:
        raise box["error"]
    return box["value"]


def _thread_gone(t: threading.Thread, patience: float = 5.0) -> None:
    """Wait until the system thread of the joined ``t`` has really ended.

    ``join`` returns when the Python part of the thread is done; its native part
    (C++ thread-locals of the back-end) may still run, and a process that exits at
    that moment aborts ("terminate called without an active exception", CP-SAT).
    """
    import time

    task = f"/proc/self/task/{t.native_id}"
    if t.native_id is None or not os.path.isdir("/proc/self/task"):
        return
    end = time.monotonic() + patience
    with deferred_signals():
        while os.path.exists(task) and time.monotonic() < end:
            time.sleep(0.001)
