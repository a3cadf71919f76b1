"""Start and stop a real PX4 SITL (``px4_sitl_default``) for the PX4 bridge.

:func:`find_px4` checks a build folder: ``bin/px4`` (executable) and ``etc/`` (the ROMFS with
``etc/init.d-posix/rcS``), as a ``px4_sitl_default`` build folder or a copy of its
``bin``/``etc`` has them. :class:`Px4Process` runs ``bin/px4 -d -i N -w ROOT ROMFS`` in a fresh
root folder per run (PX4 writes its parameters, logs and dataman there; the build folder may be
read-only).

The airframe is a PX4 airframe script of our own, written into a per-run ROMFS overlay
(``ROOT/.romfs``: links to every entry of the build's ``etc`` plus ``init.d-posix/airframes/
<id>_<name>``) and selected with ``PX4_SYS_AUTOSTART``: it sources ``rc.vtol_defaults`` and
``param set-default``s each airframe parameter, as PX4's own airframes do, then ``param set``s
the overrides. (Environment variables ``PX4_PARAM_<NAME>`` do not work for this: rcS applies
them *before* the airframe script, and a value equal to PX4's built-in default stays "default"
and then takes the airframe script's ``set-default``: ``PWM_MAIN_REV 0`` over SITL airframe 1041
reads 96, reversing an elevon.)

PX4's start-up script runs its client commands (``px4-param``, ...) from the PATH: where the
build's ``bin/px4-*`` are not links to ``px4`` (a copy that lost them) the run gets its own
links in ``ROOT/.bin``. PX4's console (stdout and stderr) goes to a log file; :meth:`tail`
shows its last lines. :meth:`stop` sends SIGTERM to PX4's process group, SIGKILL after a
timeout. PX4 in SITL binds UDP ``18570 + N`` (GCS link, sending to 14550), ``14580 + N`` (API
link, sending to ``14540 + N``) and a few more: :func:`check_ports` refuses to start a second
PX4 on the same instance (that one would fail to bind and mislead the ground station).
"""

from __future__ import annotations

import os
import shutil
import signal
import socket
import subprocess
import tempfile
import time
from collections import deque
from pathlib import Path

__all__ = ["Px4Error", "Px4Install", "Px4Process", "check_ports", "find_px4", "px4_ports"]


class Px4Error(RuntimeError):
    """A PX4 that cannot be started or that died (the message names the cause)."""


class Px4Install:
    """A PX4 SITL build: ``binary`` (``bin/px4``) and ``etc`` (its ROMFS)."""

    def __init__(self, binary: Path, etc: Path) -> None:
        self.binary, self.etc = binary, etc

    def __repr__(self) -> str:
        return f"Px4Install({str(self.binary)!r}, {str(self.etc)!r})"


def find_px4(folder: str | Path) -> Px4Install:
    """The PX4 build in ``folder`` (a ``px4_sitl_default`` build folder or a copy with the same
    ``bin/px4`` + ``etc/`` layout); :class:`Px4Error` naming what is missing otherwise."""
    root = Path(folder).expanduser()
    if not root.is_dir():
        raise Px4Error(f"--px4 {folder}: not a folder (expected a px4_sitl_default build folder"
                       " with bin/px4 and etc/)")
    binary, etc = root / "bin" / "px4", root / "etc"
    if not binary.is_file():
        raise Px4Error(f"--px4 {folder}: no bin/px4 in it (expected a px4_sitl_default build "
                       "folder: build/px4_sitl_default of PX4-Autopilot)")
    if not os.access(binary, os.X_OK):
        raise Px4Error(f"--px4 {folder}: bin/px4 is not executable")
    if not (etc / "init.d-posix" / "rcS").is_file():
        raise Px4Error(f"--px4 {folder}: no etc/init.d-posix/rcS (PX4's SITL start-up "
                       "script) next to bin/px4")
    return Px4Install(binary.resolve(), etc.resolve())


def px4_ports(instance: int) -> dict[int, str]:
    """The UDP ports PX4 SITL instance ``instance`` binds (``px4-rc.mavlink``)."""
    i = int(instance)
    return {18570 + i: "GCS link", 14580 + i: "API/offboard link",
            14280 + i: "payload link", 13030 + i: "gimbal link"}


def check_ports(instance: int) -> None:
    """Raise :class:`Px4Error` if a UDP port of PX4 instance ``instance`` is taken (another
    PX4 of that instance, or another program) or its server socket exists and answers."""
    for port, what in px4_ports(instance).items():
        s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        try:
            s.bind(("0.0.0.0", port))
        except OSError as e:
            raise Px4Error(f"UDP port {port} (PX4 instance {instance}'s {what}) is in use: "
                           f"{e.strerror}; is another PX4 instance {instance} running? Stop it"
                           " or use another --instance") from None
        finally:
            s.close()
    sock = Path(tempfile.gettempdir()) / f"px4-sock-{int(instance)}"
    if sock.exists():
        probe = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
        try:
            probe.connect(str(sock))
        except OSError:
            pass  # a stale socket of a PX4 that is gone: PX4 replaces it
        else:
            raise Px4Error(f"a PX4 server of instance {instance} is running ({sock} answers);"
                           " stop it or use another --instance")
        finally:
            probe.close()


class Px4Process:
    """One PX4 SITL run (module docstring).

    Parameters
    ----------
    install : the build (:func:`find_px4`).
    airframe : ``SYS_AUTOSTART`` of the generated airframe script (an id no airframe of the
        build uses).
    parameters : PX4 parameter name -> value, the airframe's (``param set-default``).
    overrides : name -> value set after them (``param set``).
    instance : PX4 instance N (simulator TCP port 4560 + N).
    log_path : the console log (default ``ROOT/px4-console.log``).
    root : the root folder (default: a fresh temporary folder, removed by :meth:`stop`); an
        existing one must be empty.
    name : the airframe script's name (``<airframe>_<name>``).
    """

    def __init__(self, install: Px4Install, airframe: int, parameters: dict[str, float | int],
                 *, overrides: dict[str, float | int] | None = None, instance: int = 0,
                 log_path: str | Path | None = None, root: str | Path | None = None,
                 name: str = "twing") -> None:
        self.install, self.airframe, self.instance = install, int(airframe), int(instance)
        self.parameters, self.overrides = dict(parameters), dict(overrides or {})
        self.name = name
        self._own_root = root is None
        if root is None:
            self.root = Path(tempfile.mkdtemp(prefix=f"px4-sitl-{self.instance}-"))
        else:
            self.root = Path(root)
            self.root.mkdir(parents=True, exist_ok=True)
            if any(self.root.iterdir()):
                raise Px4Error(f"PX4 root folder {self.root} is not empty (each run needs a "
                               "fresh one: parameters saved there would override the airframe)")
        self.log_path = Path(log_path) if log_path else self.root / "px4-console.log"
        self.proc: subprocess.Popen | None = None
        self._log = None

    def airframe_script(self) -> str:
        """The airframe script (module docstring)."""
        lines = ["#!/bin/sh", f"# @name {self.name} (written by twing-sim for this run)",
                 "# @type VTOL Tailsitter", "# @class VTOL", "",
                 ". ${R}etc/init.d/rc.vtol_defaults", ""]
        lines += [f"param set-default {k} {_param_text(v)}" for k, v in self.parameters.items()]
        lines += [f"param set {k} {_param_text(v)}" for k, v in self.overrides.items()]
        return "\n".join(lines) + "\n"

    def romfs(self) -> Path:
        """The per-run ROMFS overlay with the airframe script (module docstring)."""
        etc, out = self.install.etc, self.root / ".romfs"
        airframes = out / "init.d-posix" / "airframes"
        taken = [f.name for f in (etc / "init.d-posix" / "airframes").iterdir()
                 if f.name.split("_", 1)[0] == str(self.airframe)]
        if taken:
            raise Px4Error(f"airframe id {self.airframe} is taken by the build's {taken[0]}: "
                           "choose another autostart id")
        airframes.mkdir(parents=True, exist_ok=True)
        for entry in etc.iterdir():
            if entry.name != "init.d-posix":
                (out / entry.name).symlink_to(entry)
        for entry in (etc / "init.d-posix").iterdir():
            if entry.name != "airframes":
                (out / "init.d-posix" / entry.name).symlink_to(entry)
        for entry in (etc / "init.d-posix" / "airframes").iterdir():
            (airframes / entry.name).symlink_to(entry)
        script = airframes / f"{self.airframe}_{self.name}"
        script.write_text(self.airframe_script())
        script.chmod(0o755)
        return out

    def client_bin(self) -> Path:
        """The folder with PX4's client commands: the build's ``bin`` where its ``px4-*`` are
        links (or executables), else ``ROOT/.bin`` with links made from the build's list."""
        bin_dir = self.install.binary.parent
        names = _client_commands(bin_dir)
        if all(_runnable(bin_dir / n) for n in names):
            return bin_dir
        own = self.root / ".bin"
        own.mkdir(exist_ok=True)
        for n in names:
            if not (own / n).exists():
                (own / n).symlink_to(self.install.binary)
        alias = own / "px4-alias.sh"
        if not alias.exists():
            alias.symlink_to(bin_dir / "px4-alias.sh")
        return own

    def environment(self) -> dict[str, str]:
        """PX4's environment: ours with ``PX4_SYS_AUTOSTART`` (any inherited ``PX4_PARAM_*``,
        ``PX4_SIM*``, ``PX4_GZ*`` removed: they would change the airframe)."""
        env = {k: v for k, v in os.environ.items()
               if not k.startswith(("PX4_PARAM_", "PX4_SIM", "PX4_SYS_AUTOSTART", "PX4_GZ"))}
        env["PX4_SYS_AUTOSTART"] = str(self.airframe)
        env["PATH"] = f"{self.client_bin()}{os.pathsep}{env.get('PATH', '')}"
        return env

    def start(self) -> None:
        """Start PX4 (returns at once; PX4 then connects to the simulator port)."""
        check_ports(self.instance)
        cmd = [str(self.install.binary), "-d", "-i", str(self.instance), "-w", str(self.root),
               str(self.romfs())]
        env = self.environment()
        self.log_path.parent.mkdir(parents=True, exist_ok=True)
        self._log = open(self.log_path, "wb")  # noqa: SIM115 (closed by stop())
        try:
            self.proc = subprocess.Popen(cmd, cwd=self.root, env=env,
                                         stdin=subprocess.DEVNULL, stdout=self._log,
                                         stderr=subprocess.STDOUT, start_new_session=True)
        except OSError as e:
            self._log.close()
            raise Px4Error(f"cannot start {self.install.binary}: {e}") from None

    @property
    def pid(self) -> int | None:
        return None if self.proc is None else self.proc.pid

    def poll(self) -> int | None:
        """PX4's exit code, or ``None`` while it runs."""
        return None if self.proc is None else self.proc.poll()

    def tail(self, lines: int = 15) -> list[str]:
        """The console log's last ``lines`` lines."""
        try:
            with open(self.log_path, "rb") as f:
                return [s.decode(errors="replace").rstrip()
                        for s in deque(f, maxlen=int(lines))]
        except OSError:
            return []

    def died(self) -> str:
        """A message for a PX4 that exited: its code and last console lines."""
        code = self.poll()
        last = "\n".join("  | " + s for s in self.tail())
        return (f"PX4 exited with code {code} (console log {self.log_path}); its last "
                f"lines:\n{last}")

    def stop(self, timeout_s: float = 10.0) -> int | None:
        """SIGTERM to PX4's process group, SIGKILL after ``timeout_s``; the exit code. A root
        folder of our own is removed unless the log lives in it."""
        code = None
        if self.proc is not None:
            code = self.proc.poll()
            if code is None:
                code = self._signal_and_wait(signal.SIGTERM, timeout_s)
            if code is None:
                code = self._signal_and_wait(signal.SIGKILL, 5.0)
            try:  # children PX4 left in its group (none expected)
                os.killpg(self.proc.pid, signal.SIGKILL)
            except OSError:
                pass
        if self._log is not None:
            self._log.close()
            self._log = None
        if self._own_root and self.root not in self.log_path.parents:
            shutil.rmtree(self.root, ignore_errors=True)
        return code

    def _signal_and_wait(self, sig: int, timeout_s: float) -> int | None:
        try:
            os.killpg(self.proc.pid, sig)
        except OSError:
            pass
        try:
            return self.proc.wait(timeout=timeout_s)
        except subprocess.TimeoutExpired:
            return None

    def wait_for(self, pattern: str, timeout_s: float) -> bool:
        """Whether ``pattern`` appears in the console log within ``timeout_s`` (False at once
        when PX4 exits)."""
        end = time.monotonic() + timeout_s
        while time.monotonic() < end:
            try:
                if pattern in self.log_path.read_text(errors="replace"):
                    return True
            except OSError:
                pass
            if self.poll() is not None:
                return False
            time.sleep(0.05)
        return False


def _client_commands(bin_dir: Path) -> list[str]:
    """PX4's client command names: ``bin/client-commands.txt`` where present, else the
    ``px4-*`` entries of ``bin`` (``px4-alias.sh`` excluded)."""
    listing = bin_dir / "client-commands.txt"
    if listing.is_file():
        names = listing.read_text().split()
    else:
        names = [f.name for f in bin_dir.iterdir() if f.name.startswith("px4-")]
    return sorted(n for n in names if n.startswith("px4-") and not n.endswith(".sh"))


def _runnable(path: Path) -> bool:
    return path.is_symlink() or (path.is_file() and os.access(path, os.X_OK)
                                 and path.stat().st_size > 1024)


def _param_text(value: float | int) -> str:
    if isinstance(value, bool):
        return str(int(value))
    if isinstance(value, int):
        return str(value)
    return repr(float(value))
