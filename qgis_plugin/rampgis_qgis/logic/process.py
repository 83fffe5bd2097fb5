"""Running a command with its output streamed line by line, and cancellable.

:func:`run_command` is plain Python (``subprocess`` and threads): the algorithms pass
callbacks that forward lines to the Processing feedback and ask it whether the user
cancelled. The child runs in a session (process group) of its own, so cancelling stops
it *and* its worker processes (``rampgis assess`` runs a process pool).
"""

from __future__ import annotations

import os
import queue
import signal
import subprocess
import sys
import threading
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

__all__ = ["CommandResult", "Canceled", "run_command", "process_group_alive"]

LineCallback = Callable[[str], None]


class Canceled(Exception):
    """The command was stopped because the caller asked for it."""


@dataclass
class CommandResult:
    """Exit status and the output lines of a finished command."""

    returncode: int
    pid: int
    stdout: list[str] = field(default_factory=list)
    stderr: list[str] = field(default_factory=list)
    elapsed_s: float = 0.0


def _reader(stream, name: str, q: queue.Queue) -> None:
    try:
        for raw in iter(stream.readline, ""):
            q.put((name, raw.rstrip("\n")))
    finally:
        q.put((name, None))


def _popen_kwargs() -> dict:
    if sys.platform == "win32":
        flags = getattr(subprocess, "CREATE_NEW_PROCESS_GROUP", 0) | getattr(
            subprocess, "CREATE_NO_WINDOW", 0)
        return {"creationflags": flags}
    return {"start_new_session": True}


def _stop(proc: subprocess.Popen, grace_s: float) -> None:
    """Terminate *proc* and its process group; kill what is left after *grace_s*."""
    if sys.platform == "win32":
        proc.terminate()
    else:
        try:
            os.killpg(proc.pid, signal.SIGTERM)
        except ProcessLookupError:
            pass
    try:
        proc.wait(timeout=grace_s)
    except subprocess.TimeoutExpired:
        if sys.platform == "win32":
            proc.kill()
        else:
            try:
                os.killpg(proc.pid, signal.SIGKILL)
            except ProcessLookupError:
                pass
        proc.wait(timeout=grace_s)
    if sys.platform != "win32":  # workers that ignored SIGTERM and outlived the leader
        deadline = time.monotonic() + grace_s
        while process_group_alive(proc.pid) and time.monotonic() < deadline:
            time.sleep(0.05)
        if process_group_alive(proc.pid):
            try:
                os.killpg(proc.pid, signal.SIGKILL)
            except ProcessLookupError:
                pass


def process_group_alive(pgid: int) -> bool:
    """Whether any process of the group *pgid* still exists (POSIX)."""
    try:
        os.killpg(pgid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def run_command(cmd: Sequence[str], *, on_stdout: LineCallback | None = None,
                on_stderr: LineCallback | None = None,
                is_canceled: Callable[[], bool] | None = None,
                on_start: Callable[[int], None] | None = None,
                env: dict[str, str] | None = None, cwd: str | None = None,
                poll_s: float = 0.1, grace_s: float = 5.0) -> CommandResult:
    """Run *cmd*, calling *on_stdout* / *on_stderr* with each line as it comes.

    Callbacks run in the calling thread. Every *poll_s* seconds *is_canceled* is asked;
    when it answers true the process group is terminated (killed after *grace_s*) and
    :class:`Canceled` is raised once it is gone.

    Raises
    ------
    FileNotFoundError
        The executable does not exist.
    Canceled
        *is_canceled* turned true.
    """
    t0 = time.monotonic()
    run_env = dict(os.environ if env is None else env)
    run_env.setdefault("PYTHONUNBUFFERED", "1")
    run_env.setdefault("PYTHONIOENCODING", "utf-8")
    run_env["NO_COLOR"] = "1"
    run_env["TERM"] = "dumb"
    proc = subprocess.Popen(list(cmd), stdin=subprocess.DEVNULL, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, encoding="utf-8",
                            errors="replace", bufsize=1, env=run_env, cwd=cwd,
                            **_popen_kwargs())
    if on_start is not None:
        on_start(proc.pid)
    result = CommandResult(returncode=-1, pid=proc.pid)
    q: queue.Queue = queue.Queue()
    threads = [threading.Thread(target=_reader, args=(s, n, q), daemon=True)
               for s, n in ((proc.stdout, "stdout"), (proc.stderr, "stderr"))]
    for t in threads:
        t.start()
    open_streams = 2
    try:
        while open_streams or proc.poll() is None:
            if is_canceled is not None and is_canceled():
                _stop(proc, grace_s)
                raise Canceled(f"{os.path.basename(cmd[0])} stopped on request "
                               f"after {time.monotonic() - t0:.1f}s")
            try:
                name, line = q.get(timeout=poll_s)
            except queue.Empty:
                continue
            if line is None:
                open_streams -= 1
                continue
            if name == "stdout":
                result.stdout.append(line)
                if on_stdout is not None:
                    on_stdout(line)
            else:
                result.stderr.append(line)
                if on_stderr is not None:
                    on_stderr(line)
    except BaseException:
        if proc.poll() is None:
            _stop(proc, grace_s)
        raise
    finally:
        for t in threads:
            t.join(timeout=1.0)
        for s in (proc.stdout, proc.stderr):
            if s is not None:
                s.close()
    result.returncode = proc.wait()
    result.elapsed_s = time.monotonic() - t0
    return result
