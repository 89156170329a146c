"""Supervision of puma_launch's processes (no ROS in here): they die with their launcher.

Two mechanisms, because a SIGKILLed launcher runs no code of its own:

* ``parent_death_preexec(signum)``: the preexec_fn of each child (Linux): prctl
  PR_SET_PDEATHSIG, so the kernel sends ``signum`` to the child the moment the launcher dies.
  It reaches the direct child only, not its grandchildren, and exists on Linux alone.
* ``start_watchdog(grace)``: a small process of its own (its own session, so no signal to the
  launcher's group reaches it) that holds the read end of a pipe from the launcher. The launcher
  writes each child's process group into it; when the pipe ends without the word ``released``
  (the launcher died: the kernel closes its end) or the launcher's pid is gone, the watchdog
  stops every group it was given: SIGINT, then SIGTERM and SIGKILL ``grace`` s apart. It covers
  whole groups and every platform with POSIX signals.

``clean_stale_folders()``: the ``puma_launch_*`` temporary folders of launchers that died
without removing them (SIGKILL), each named by its owner's pid, are removed at the next start;
a folder whose owner is alive is left alone.
"""
import ctypes
import os
import select
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

PR_SET_PDEATHSIG = 1
RELEASED = "released"       # the launcher stopped its nodes itself: the watchdog ends
FOLDER_PREFIX = "puma_launch_"
WATCH_PERIOD = 0.2          # s between the watchdog's checks of the launcher's pid


def _libc():
    try:
        return ctypes.CDLL(None, use_errno=True)
    except OSError:
        return None


def parent_death_preexec(signum=signal.SIGINT, parent_pid=None):
    """A preexec_fn: the child gets ``signum`` when its parent dies (Linux prctl), or None where
    prctl does not exist (then the watchdog alone supervises)."""
    if not sys.platform.startswith("linux"):
        return None
    libc = _libc()
    if libc is None or not hasattr(libc, "prctl"):
        return None
    parent = os.getpid() if parent_pid is None else parent_pid

    def preexec():
        libc.prctl(PR_SET_PDEATHSIG, int(signum), 0, 0, 0)
        # the launcher may have died between the fork and the prctl: no signal would come
        if os.getppid() != parent:
            os.kill(os.getpid(), signal.SIGKILL)
    return preexec


class Watchdog:
    """The launcher's side of the watchdog process: ``watch(pgid)`` per child, ``release()`` once
    the launcher stopped them itself."""

    def __init__(self, grace: float):
        code = "from puma_force_control.tools.supervision import watchdog_main; watchdog_main()"
        self.proc = subprocess.Popen(
            [sys.executable, "-c", code, str(os.getpid()), str(float(grace))],
            stdin=subprocess.PIPE, stdout=subprocess.DEVNULL, stderr=None, text=True,
            start_new_session=True, close_fds=True)

    def _write(self, line: str):
        try:
            self.proc.stdin.write(line + "\n")
            self.proc.stdin.flush()
        except (BrokenPipeError, OSError, ValueError):  # the watchdog is gone: prctl remains
            pass

    def watch(self, pgid: int):
        self._write(str(int(pgid)))

    def release(self):
        self._write(RELEASED)
        try:
            self.proc.stdin.close()
        except OSError:
            pass
        try:
            self.proc.wait(5.0)
        except subprocess.TimeoutExpired:
            self.proc.kill()


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def _group_alive(pgid: int) -> bool:
    try:
        os.killpg(pgid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def stop_groups(groups, grace: float):
    """SIGINT, SIGTERM, SIGKILL to each live group, ``grace`` s apart."""
    for sig in (signal.SIGINT, signal.SIGTERM, signal.SIGKILL):
        alive = [g for g in groups if _group_alive(g)]
        if not alive:
            return
        for group in alive:
            try:
                os.killpg(group, sig)
            except ProcessLookupError:
                pass
        end = time.monotonic() + grace
        while time.monotonic() < end and any(_group_alive(g) for g in alive):
            time.sleep(0.05)


def watchdog_main(argv=None):
    """The watchdog process: argv = launcher pid, grace (s); process groups on stdin."""
    argv = sys.argv[1:] if argv is None else argv
    launcher, grace = int(argv[0]), float(argv[1])
    signal.signal(signal.SIGINT, signal.SIG_IGN)   # only the launcher's death ends it
    groups, buffer, fd = [], "", sys.stdin.fileno()
    while True:
        ready, _, _ = select.select([fd], [], [], WATCH_PERIOD)
        if ready:
            chunk = os.read(fd, 4096).decode(errors="replace")
            if not chunk:        # the pipe ended: the launcher exited
                break
            buffer += chunk
            *lines, buffer = buffer.split("\n")
            for line in lines:
                if line.strip() == RELEASED:
                    return
                if line.strip().isdigit():
                    groups.append(int(line))
        elif not _alive(launcher) or os.getppid() != launcher:
            break
    stop_groups(groups, grace)


def folder_owner(path: Path):
    """The pid in a launcher folder's name (``puma_launch_<pid>_<random>``), or None."""
    parts = path.name[len(FOLDER_PREFIX):].split("_", 1)
    return int(parts[0]) if parts and parts[0].isdigit() else None


def make_run_folder() -> tempfile.TemporaryDirectory:
    """The launcher's temporary folder, named by its pid (clean_stale_folders reads it)."""
    return tempfile.TemporaryDirectory(prefix=f"{FOLDER_PREFIX}{os.getpid()}_")


def clean_stale_folders(root=None) -> list:
    """Remove the ``puma_launch_<pid>_*`` folders in ``root`` (the temp dir) whose owner is dead
    and that belong to this user; returns the paths removed."""
    root = Path(root or tempfile.gettempdir())
    removed = []
    for path in root.glob(f"{FOLDER_PREFIX}*"):
        owner = folder_owner(path)
        try:
            mine = path.is_dir() and path.stat().st_uid == os.getuid()
        except OSError:
            continue
        if owner is None or not mine or owner == os.getpid() or _alive(owner):
            continue
        shutil.rmtree(path, ignore_errors=True)
        removed.append(path)
    return removed
