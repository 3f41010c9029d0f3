"""A function of this package run in a child process (the supervised run, the validation probe).

:func:`start` runs ``entry(job, early)`` (``entry`` named ``"module:function"``) in a child process
and returns a handle with the :class:`subprocess.Popen` methods the callers use (``pid``, ``poll``,
``wait``, ``send_signal``, ``kill``, ``returncode``): the child's exit code is ``entry``'s return
value; a child killed by a signal has ``returncode`` ``-signal`` (as ``Popen``).

On Linux, in a process without other Python threads, the child is a ``fork`` of this process: it
starts with everything this process has imported (numpy, fmpy, lxml, the engine), which is most of
a fresh interpreter's start-up (~0.2 s per run). Elsewhere (or with other threads running, whose
locks a fork could copy held) it is a fresh interpreter (``python -c``, the module imported there).

Either way the child has stdin from /dev/null, stderr into ``stderr_path`` (if given), the
``env`` variables set, its own session if ``new_session`` (a terminal's Ctrl-C then reaches only
the parent, which forwards it), and SIGINT/SIGTERM arriving before ``entry`` installs its own
handlers are collected in ``early`` (signal numbers), never lost and never the default action.
An object the parent already holds (e.g. the opened system) can be handed to a forked child with
``inherit``: the child gets it from :func:`inherited` (``None`` in a fresh interpreter, which must make
its own from ``job``).
"""
from __future__ import annotations

import contextlib
import importlib
import json
import os
import signal
import subprocess
import sys
import threading
import time
import warnings
from pathlib import Path
from typing import Any, Optional

#: signals a child notes from its very start (see the module docstring)
EARLY_SIGNALS = (signal.SIGINT, signal.SIGTERM)

_BOOT = """
import json, signal, sys
early = []
for s in (signal.SIGINT, signal.SIGTERM):
    signal.signal(s, lambda signum, frame: early.append(signum))
from orchestrator.child import _entry
sys.exit(_entry(sys.argv[1])(json.loads(sys.argv[2]), early))
"""


#: the object :func:`start`'s ``inherit`` handed to this process, if it is a forked child
_inherited: Any = None


def inherited() -> Any:
    """What the parent passed as ``inherit`` to :func:`start`, in a forked child; ``None`` otherwise."""
    return _inherited


def _entry(name: str) -> Any:
    module, _, function = name.partition(":")
    return getattr(importlib.import_module(module), function)


def forks() -> bool:
    """Whether :func:`start` forks this process (else it starts a fresh interpreter)."""
    return sys.platform.startswith("linux") and hasattr(os, "fork") and threading.active_count() == 1


def start(entry: str, job: dict, *, stderr_path: Optional[Path] = None, stdout_path: Optional[Path] = None,
          env: Optional[dict[str, str]] = None, new_session: bool = False, inherit: Any = None) -> Any:
    """Run ``entry(job, early)`` in a child process (see the module docstring); returns its handle.
    ``stdout_path``: the child's stdout goes there (default: this process's); ``inherit``: what a
    forked child's :func:`inherited` returns (a fresh interpreter gets ``None``)."""
    env = dict(env or {})
    if not forks():
        with contextlib.ExitStack() as files:
            err = files.enter_context(open(stderr_path or os.devnull, "wb"))
            out = None if stdout_path is None else files.enter_context(open(stdout_path, "wb"))
            return subprocess.Popen([sys.executable, "-c", _BOOT, entry, json.dumps(job)], stdin=subprocess.DEVNULL,
                                    stdout=out, stderr=err, env=dict(os.environ, **env), start_new_session=new_session)
    function = _entry(entry)
    for stream in (sys.stdout, sys.stderr):  # nothing buffered here is written twice
        with contextlib.suppress(Exception):
            stream.flush()
    mask = signal.pthread_sigmask(signal.SIG_BLOCK, EARLY_SIGNALS)  # delivered after the fork, to the right handler
    try:
        with warnings.catch_warnings():
            # Python >= 3.12 warns about forking with native threads (numpy's BLAS pool, idle): the child
            # only runs this package's code on its main thread and leaves with os._exit
            warnings.simplefilter("ignore", DeprecationWarning)
            pid = os.fork()
        if pid == 0:
            _run_forked(function, job, stderr_path, stdout_path, env, new_session, mask, inherit)  # never returns
    finally:
        signal.pthread_sigmask(signal.SIG_SETMASK, mask)
    return ForkedChild(pid)


def _run_forked(function: Any, job: dict, stderr_path: Optional[Path], stdout_path: Optional[Path],
                env: dict[str, str], new_session: bool, mask: Any, inherit: Any) -> None:
    global _inherited
    _inherited = inherit
    code = 1
    try:
        early: list[int] = []
        for s in EARLY_SIGNALS:
            signal.signal(s, lambda signum, frame: early.append(signum))
        if new_session:
            os.setsid()
        fd = os.open(os.devnull, os.O_RDONLY)
        os.dup2(fd, 0)
        os.close(fd)
        for path, target, name in ((stdout_path, 1, "stdout"), (stderr_path, 2, "stderr")):
            if path is not None:
                fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o644)
                os.dup2(fd, target)
                os.close(fd)
                # Python's stream too (this process's may be something else, e.g. a test's capture)
                setattr(sys, name, open(target, "w", buffering=1, errors="backslashreplace", closefd=False))
        import faulthandler

        if faulthandler.is_enabled():  # (e.g. under pytest) its dump goes to the child's stderr too
            faulthandler.enable(2)
        os.environ.update(env)
        import tempfile

        tempfile.tempdir = None  # found again from $TMPDIR
        signal.pthread_sigmask(signal.SIG_SETMASK, mask)
        code = function(job, early)
    except SystemExit as e:
        code = e.code if isinstance(e.code, int) else 1
    except BaseException:  # noqa: BLE001 - reported on the child's stderr, as an interpreter would
        import traceback

        with contextlib.suppress(Exception):
            traceback.print_exc()
        code = 1
    finally:
        for stream in (sys.stdout, sys.stderr):
            with contextlib.suppress(Exception):
                stream.flush()
        os._exit(code if isinstance(code, int) else 1)


class ForkedChild:
    """A forked child with the :class:`subprocess.Popen` methods :mod:`orchestrator` uses."""

    def __init__(self, pid: int) -> None:
        self.pid = pid
        self.returncode: Optional[int] = None
        try:
            self._pidfd: Optional[int] = os.pidfd_open(pid)  # woken the moment the child ends
        except (AttributeError, OSError):
            self._pidfd = None

    def poll(self) -> Optional[int]:
        if self.returncode is None:
            pid, status = os.waitpid(self.pid, os.WNOHANG)
            if pid == self.pid:
                self.returncode = os.waitstatus_to_exitcode(status)
                self._close()
        return self.returncode

    def wait(self, timeout: Optional[float] = None) -> int:
        if timeout is None:
            while self.poll() is None:
                self._sleep(1.0)
            return self.returncode  # type: ignore[return-value]
        deadline = time.monotonic() + timeout
        while self.poll() is None:
            left = deadline - time.monotonic()
            if left <= 0:
                raise subprocess.TimeoutExpired(f"pid {self.pid}", timeout)
            self._sleep(left)
        return self.returncode  # type: ignore[return-value]

    def _sleep(self, seconds: float) -> None:
        if self._pidfd is None:
            time.sleep(min(seconds, 0.005))
        else:
            import select

            select.select([self._pidfd], [], [], seconds)

    def send_signal(self, signum: int) -> None:
        if self.poll() is None:
            os.kill(self.pid, signum)

    def kill(self) -> None:
        self.send_signal(signal.SIGKILL)

    def _close(self) -> None:
        if self._pidfd is not None:
            os.close(self._pidfd)
            self._pidfd = None

    def __del__(self) -> None:
        self._close()
