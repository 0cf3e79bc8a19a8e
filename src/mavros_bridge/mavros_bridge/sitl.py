"""Start and stop an ArduCopter SITL binary on loopback (no ROS).

For the integration tests (``test_mavros_bridge_sitl.py``) and for dry runs of
the bridge against a real autopilot:

    python -m mavros_bridge.sitl [--binary PATH] [--link-port 14550] [--gcs-port 14560] \\
        [--defaults extra.parm] [--param PLND_ENABLED=1] [--speedup 1]

then, in another shell, the bridge on the link port:

    ./dev run mavros_bridge mavros_bridge_node --ros-args --params-file config/mavros_bridge.yaml \\
        -p connection_url:=udpin:127.0.0.1:14550

The binary is ``--binary`` or the environment variable ``ARDUPILOT_SITL`` (path
of ``arducopter``); its defaults file is ``ARDUPILOT_SITL_DEFAULTS`` or
``copter.parm`` beside the binary. Extra defaults files and ``--param``
values (written to ``params.parm`` in the scratch directory) are loaded after
it (ArduPilot's comma-separated ``--defaults`` list: later files win); they
apply at boot, so parameters that need a reboot (``PLND_TYPE``,
``RNGFND1_TYPE``) need none.

What the launcher does:

* a fresh scratch working directory (ArduPilot writes ``eeprom.bin``, logs
  and terrain there), removed on stop unless it was given;
* every MAVLink port on loopback: SERIAL0 (the "GCS") and SERIAL1 (the link
  under test) are ``udpclient:127.0.0.1:PORT`` (SITL sends to the port, so
  the peer listens there: pymavlink / the bridge ``udpin:127.0.0.1:PORT``);
  SERIAL2..8 are ``none`` (by default SITL listens on TCP 0.0.0.0:5762+).
  The simulated RC input is the one socket SITL binds to 0.0.0.0 whatever
  we say (``--rc-in-port``, UDP): it gets a free port, not 5501, so two
  instances do not share it. SERIAL0 is the one MAVLink channel ArduPilot
  accepts unsigned messages on when signing is set up: put the link under
  test on SERIAL1;
* its own process group (``start_new_session``), killed (SIGTERM, then
  SIGKILL) on :meth:`ArduCopterSitl.stop`, at interpreter exit (``atexit``)
  and, on Linux, when the starting process dies (``PR_SET_PDEATHSIG``: when
  the *thread* that started it ends, so start it from the main thread or one
  that outlives it; SITL itself also exits when its parent is gone).
"""

from __future__ import annotations

import argparse
import atexit
import ctypes
import os
import shutil
import signal
import socket
import subprocess
import sys
import tempfile
import time
from collections.abc import Mapping, Sequence
from pathlib import Path

ENV_BINARY = "ARDUPILOT_SITL"
ENV_DEFAULTS = "ARDUPILOT_SITL_DEFAULTS"
DEFAULTS_NAME = "copter.parm"
# SITL's serial ports SERIAL0..8 (3 and 4 are its simulated GPS units); 0 and 1 are ours.
_UNUSED_SERIALS = (2, 5, 6, 7, 8)

_live: set[ArduCopterSitl] = set()


def free_udp_port() -> int:
    """A UDP port free on loopback now (the OS's choice)."""
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _env_path(value: str, bases: Sequence[str | os.PathLike]) -> Path:
    """A path from the environment; a relative one is tried against each base (first: the cwd)."""
    path = Path(value).expanduser()
    if path.is_absolute():
        return path
    for base in (Path.cwd(), *bases):
        if (Path(base) / path).exists():
            return (Path(base) / path).resolve()
    return path


def binary_from_env(env: Mapping[str, str] | None = None,
                    bases: Sequence[str | os.PathLike] = ()) -> Path | None:
    """``ARDUPILOT_SITL`` as a path (relative: to the cwd or one of ``bases``), None if unset or empty."""
    value = (os.environ if env is None else env).get(ENV_BINARY, "").strip()
    return _env_path(value, bases) if value else None


def defaults_for(binary: str | os.PathLike, env: Mapping[str, str] | None = None,
                 bases: Sequence[str | os.PathLike] = ()) -> Path:
    """``ARDUPILOT_SITL_DEFAULTS``, else ``copter.parm`` beside the binary."""
    value = (os.environ if env is None else env).get(ENV_DEFAULTS, "").strip()
    return _env_path(value, bases) if value else Path(binary).parent / DEFAULTS_NAME


def unusable_reason(binary: Path | None, env: Mapping[str, str] | None = None,
                    bases: Sequence[str | os.PathLike] = ()) -> str | None:
    """Why this binary cannot be run (for a skip message), or None if it can."""
    if binary is None:
        return (f"{ENV_BINARY} not set: path of an ArduCopter SITL binary (arducopter; its defaults "
                f"file {DEFAULTS_NAME} beside it or ${ENV_DEFAULTS}); ./dev test sets it to "
                "../shared/tools/ardupilot-sitl/arducopter when that exists; to build one see the "
                "mavros_bridge README, 'ArduCopter SITL'")
    if not binary.is_file() or not os.access(binary, os.X_OK):
        return f"{ENV_BINARY}={binary}: not an executable file"
    defaults = defaults_for(binary, env, bases)
    if not defaults.is_file():
        return f"{ENV_BINARY}={binary}: no defaults file {defaults} (set {ENV_DEFAULTS})"
    return None


try:  # resolved here, not in the forked child (a dlopen there could deadlock on a thread's lock)
    _prctl = ctypes.CDLL(None, use_errno=True).prctl if sys.platform == "linux" else None
except (OSError, AttributeError):
    _prctl = None


def _die_with_parent() -> None:  # runs in the child between fork and exec
    if _prctl is not None:
        _prctl(1, int(signal.SIGKILL))  # PR_SET_PDEATHSIG


class ArduCopterSitl:
    """One ArduCopter SITL process on loopback, in a scratch directory and its own process group.

    ``gcs_port`` (SERIAL0) and ``link_port`` (SERIAL1) are UDP ports SITL
    sends to; listen on them with ``udpin:127.0.0.1:PORT``. ``params`` are
    written to a defaults file loaded after ``defaults`` (boot values, no
    reboot needed). ``speedup`` is SIM_SPEEDUP at boot (it can be changed at
    run time with PARAM_SET).
    """

    def __init__(self, binary: str | os.PathLike, defaults: Sequence[str | os.PathLike] | None = None,
                 *, link_port: int | None = None, gcs_port: int | None = None,
                 params: Mapping[str, float] | None = None, speedup: float = 1.0, model: str = "+",
                 home: str | None = None, workdir: str | os.PathLike | None = None,
                 extra_args: Sequence[str] = ()):
        self.binary = Path(binary).resolve()
        self.defaults = [Path(d).resolve() for d in
                         (defaults if defaults is not None else [defaults_for(self.binary)])]
        self.link_port = link_port or free_udp_port()
        self.gcs_port = gcs_port or free_udp_port()
        self.rc_in_port = free_udp_port()
        self.params = dict(params or {})
        self.speedup = float(speedup)
        self.model = model
        self.home = home
        self.extra_args = list(extra_args)
        self._own_workdir = workdir is None
        self.workdir = Path(workdir) if workdir is not None else None
        self.proc: subprocess.Popen | None = None
        self.started_monotonic: float | None = None
        self._log = None
        self._final_output = ""

    # --- the URLs the peers use (they listen; SITL sends)
    @property
    def link_url(self) -> str:
        return f"udpin:127.0.0.1:{self.link_port}"

    @property
    def gcs_url(self) -> str:
        return f"udpin:127.0.0.1:{self.gcs_port}"

    @property
    def log_path(self) -> Path | None:
        return self.workdir / "arducopter.log" if self.workdir else None

    def command(self) -> list[str]:
        defaults = [str(d) for d in self.defaults]
        if self.params:
            defaults.append(str((self.workdir or Path("WORKDIR")) / "params.parm"))
        cmd = [str(self.binary), "--model", self.model, "--speedup", f"{self.speedup:g}",
               "--defaults", ",".join(defaults), "-I0", "--sim-address", "127.0.0.1",
               "--rc-in-port", str(self.rc_in_port),
               "--serial0", f"udpclient:127.0.0.1:{self.gcs_port}",
               "--serial1", f"udpclient:127.0.0.1:{self.link_port}"]
        for n in _UNUSED_SERIALS:
            cmd += [f"--serial{n}", "none:"]
        if self.home:
            cmd += ["--home", self.home]
        return cmd + self.extra_args

    def start(self) -> ArduCopterSitl:
        if self.proc is not None:
            raise RuntimeError("SITL already started")
        for d in self.defaults:
            if not d.is_file():
                raise FileNotFoundError(f"SITL defaults file {d} not found")
        if self.workdir is None:
            self.workdir = Path(tempfile.mkdtemp(prefix="arducopter-sitl-"))
        self.workdir.mkdir(parents=True, exist_ok=True)
        if self.params:
            lines = [f"{name} {value:g}" if isinstance(value, float) else f"{name} {value}"
                     for name, value in self.params.items()]
            (self.workdir / "params.parm").write_text("\n".join(lines) + "\n")
        self._log = open(self.log_path, "wb")  # noqa: SIM115 - closed in stop()
        self.proc = subprocess.Popen(self.command(), cwd=self.workdir, stdin=subprocess.DEVNULL,
                                     stdout=self._log, stderr=subprocess.STDOUT, start_new_session=True,
                                     preexec_fn=_die_with_parent if _prctl is not None else None)
        self.started_monotonic = time.monotonic()
        _live.add(self)
        return self

    def running(self) -> bool:
        return self.proc is not None and self.proc.poll() is None

    def output(self, tail_chars: int = 4000) -> str:
        """The end of SITL's console output (for assertion messages)."""
        try:
            return self.log_path.read_text(errors="replace")[-tail_chars:]
        except (OSError, AttributeError):  # removed with the scratch directory: what it was
            return self._final_output[-tail_chars:]

    def stop(self, timeout_s: float = 5.0) -> int | None:
        """Kill SITL's process group (SIGTERM, then SIGKILL); returns its exit code."""
        _live.discard(self)
        code = None
        if self.proc is not None:
            for sig, wait_s in ((signal.SIGTERM, timeout_s), (signal.SIGKILL, timeout_s)):
                try:
                    os.killpg(self.proc.pid, sig)
                except ProcessLookupError:
                    pass
                try:
                    code = self.proc.wait(wait_s)
                    break
                except subprocess.TimeoutExpired:
                    continue
            # Anything left in the group (SITL starts no children, but be sure).
            try:
                os.killpg(self.proc.pid, signal.SIGKILL)
            except (ProcessLookupError, PermissionError):
                pass
        if self._log is not None:
            self._log.close()
            self._log = None
            self._final_output = self.output(1 << 20)
        if self._own_workdir and self.workdir is not None:
            shutil.rmtree(self.workdir, ignore_errors=True)
        return code

    def __enter__(self) -> ArduCopterSitl:
        return self.start() if self.proc is None else self

    def __exit__(self, *exc) -> None:
        self.stop()


@atexit.register
def _stop_all() -> None:
    for sitl in list(_live):
        sitl.stop(timeout_s=2.0)


def _parse_param(text: str) -> tuple[str, float]:
    name, sep, value = text.partition("=")
    if not sep or not name:
        raise argparse.ArgumentTypeError(f"expected NAME=VALUE, got {text!r}")
    return name.strip().upper(), float(value)


def main(argv: Sequence[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m mavros_bridge.sitl", description=__doc__.split("\n\n")[0])
    ap.add_argument("--binary", help=f"arducopter binary (default: ${ENV_BINARY})")
    ap.add_argument("--defaults", action="append", default=[],
                    help=f"extra defaults file after ${ENV_DEFAULTS} / copter.parm (repeatable)")
    ap.add_argument("--param", action="append", type=_parse_param, default=[], metavar="NAME=VALUE",
                    help="boot value of a parameter (repeatable)")
    ap.add_argument("--link-port", type=int, default=14550, help="SERIAL1 UDP port (the bridge's)")
    ap.add_argument("--gcs-port", type=int, default=14560, help="SERIAL0 UDP port (a GCS)")
    ap.add_argument("--speedup", type=float, default=1.0)
    ap.add_argument("--home", help="lat,lng,alt,yaw (default: SITL's)")
    ap.add_argument("--workdir", help="working directory (default: a scratch directory, removed)")
    args = ap.parse_args(argv)
    binary = Path(args.binary) if args.binary else binary_from_env()
    reason = unusable_reason(binary)
    if reason:
        print(f"sitl: {reason}", file=sys.stderr)
        return 2
    sitl = ArduCopterSitl(binary, [defaults_for(binary), *args.defaults], link_port=args.link_port,
                          gcs_port=args.gcs_port, params=dict(args.param), speedup=args.speedup,
                          home=args.home, workdir=args.workdir)
    stop = []
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, lambda *_: stop.append(1))
    sitl.start()
    print(f"sitl: pid {sitl.proc.pid} in {sitl.workdir}\n"
          f"  link (SERIAL1): {sitl.link_url}  e.g. -p connection_url:={sitl.link_url}\n"
          f"  GCS  (SERIAL0): {sitl.gcs_url}\n  Ctrl-C stops it", flush=True)
    try:
        while not stop and sitl.running():
            time.sleep(0.2)
    finally:
        code = sitl.stop()
    if not stop:
        print(f"sitl: SITL exited with code {code}:\n{sitl.output()}", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
