"""Subprocesses the tests start, so that none outlives its test.

Each one leads a process group of its own (a new session), so that ending it
ends what it started too (a ``dask worker``'s nanny and worker, a script's
cluster). :func:`stop` kills the group while the leader is not yet reaped, so
that its PID, which is the group's id, cannot have gone to another process.
"""

from __future__ import annotations

import os
import signal
import subprocess
import time
from contextlib import suppress


def start(args, **kwargs) -> subprocess.Popen:
    """``subprocess.Popen(args, **kwargs)`` leading a process group of its own;
    end it with :func:`stop` (in a ``finally`` or a fixture's teardown)."""
    return subprocess.Popen(args, start_new_session=True, **kwargs)


def _signal_group(proc: subprocess.Popen, signum: int) -> None:
    with suppress(ProcessLookupError, PermissionError):
        os.killpg(proc.pid, signum)


def _exited(proc: subprocess.Popen) -> bool:
    """Has ``proc`` exited? (without reaping it: its PID stays the group's)"""
    flags = os.WEXITED | os.WNOHANG | os.WNOWAIT
    try:
        return os.waitid(os.P_PID, proc.pid, flags) is not None
    except ChildProcessError:
        return True


def stop(*procs: subprocess.Popen, grace_s: float = 0.0) -> None:
    """End each of ``procs`` (started by :func:`start`) and every process of its
    group if it has not been reaped yet, and reap it; a no-op for one that was.

    Parameters
    ----------
    *procs : subprocess.Popen
        The processes.
    grace_s : float
        First ask the groups to end (SIGTERM) and wait up to this long, s, for
        their leaders to exit; then SIGKILL whatever is left of them.
    """
    running = [proc for proc in procs if proc.returncode is None]
    if grace_s > 0:
        for proc in running:
            _signal_group(proc, signal.SIGTERM)
        deadline = time.monotonic() + grace_s
        while not all(map(_exited, running)) and time.monotonic() < deadline:
            time.sleep(0.05)
    for proc in running:
        _signal_group(proc, signal.SIGKILL)
    for proc in procs:
        proc.communicate()


def run(args, timeout: float, **kwargs) -> subprocess.CompletedProcess:
    """``subprocess.run(args, capture_output=True, text=True, timeout=timeout,
    **kwargs)`` in a process group of its own: on a timeout (or any error,
    Ctrl-C too) the whole group is killed, not only the command."""
    proc = start(args, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, **kwargs)
    try:
        out, err = proc.communicate(timeout=timeout)
    except BaseException:
        stop(proc)
        raise
    return subprocess.CompletedProcess(args, proc.returncode, out, err)
