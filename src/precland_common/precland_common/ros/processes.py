"""Start and stop ROS 2 nodes as separate processes, exactly as `ros2 run` finds them.

`ros2 run PKG EXE` looks up the package prefix in the ament index
(AMENT_PREFIX_PATH) and runs ``<prefix>/lib/<PKG>/<EXE>``. :func:`find_executable`
does the same, so the start script and the tests exercise the very files a
real ROS 2 install would run. Each node gets its own process group and is
stopped with SIGINT to that group (what Ctrl-C in a terminal does), then
SIGTERM and SIGKILL if it does not exit in time: no orphans.
"""

from __future__ import annotations

import os
import signal
import subprocess
import time
from pathlib import Path

from ament_index_python.packages import PackageNotFoundError, get_package_prefix


class ExecutableNotFound(RuntimeError):
    pass


def find_executable(package: str, executable: str) -> Path:
    """Path of ``executable`` of ``package`` as `ros2 run` resolves it."""
    try:
        prefix = get_package_prefix(package)
    except PackageNotFoundError as exc:
        raise ExecutableNotFound(f"package '{package}' not found in AMENT_PREFIX_PATH") from exc
    path = Path(prefix) / "lib" / package / executable
    if not (path.is_file() and os.access(path, os.X_OK)):
        raise ExecutableNotFound(f"no executable '{executable}' in {path.parent}")
    return path


class NodeProcess:
    """One node in its own process group; ``stop()`` is safe to call twice."""

    def __init__(self, package: str, executable: str, args=(), env=None,
                 log_path: Path | None = None, name: str | None = None, sigint_ignored: bool = False,
                 pass_fds: tuple[int, ...] = ()):
        """``sigint_ignored``: start it as a shell script's ``cmd &`` does (SIGINT ignored), for tests.
        ``pass_fds``: e.g. a domain lease's lock (``DomainLease.fds``), held while the node lives."""
        self.name = name or executable
        self.path = find_executable(package, executable)
        self.log_path = log_path
        self._log = open(log_path, "wb") if log_path else subprocess.DEVNULL
        self.proc = subprocess.Popen(
            [str(self.path), *args], env=env, stdout=self._log, stderr=subprocess.STDOUT,
            stdin=subprocess.DEVNULL, start_new_session=True, pass_fds=pass_fds,
            preexec_fn=(lambda: signal.signal(signal.SIGINT, signal.SIG_IGN)) if sigint_ignored else None)

    @property
    def pid(self) -> int:
        return self.proc.pid

    def poll(self):
        return self.proc.poll()

    def _signal_group(self, sig) -> None:
        try:
            os.killpg(self.proc.pid, sig)
        except ProcessLookupError:
            pass

    def stop(self, timeout_s: float = 5.0) -> int:
        """SIGINT to the group, then SIGTERM, then SIGKILL; returns the exit code."""
        for sig, wait_s in ((signal.SIGINT, timeout_s), (signal.SIGTERM, 2.0), (signal.SIGKILL, 2.0)):
            if self.proc.poll() is not None:
                break
            self._signal_group(sig)
            try:
                self.proc.wait(wait_s)
            except subprocess.TimeoutExpired:
                continue
        # Children the node may have left in its group.
        self._signal_group(signal.SIGKILL)
        if self._log is not subprocess.DEVNULL:
            self._log.close()
        return self.proc.returncode

    def output(self) -> str:
        if self.log_path and self.log_path.exists():
            return self.log_path.read_text(errors="replace")
        return ""


def wait_until(predicate, timeout_s: float, poll_s: float = 0.02) -> bool:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if predicate():
            return True
        time.sleep(poll_s)
    return bool(predicate())
