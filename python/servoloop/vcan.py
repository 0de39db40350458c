#!/usr/bin/env python3
"""Run a command where SocketCAN vcan interfaces exist; return its exit status.

Native mode creates vcan0..vcan{N-1} (CAN FD, mtu 72) on the host kernel. UML mode, for hosts
whose kernel has no CAN (VMs, containers, CI runners), boots a throwaway User-Mode Linux guest
with the host filesystem as its root and runs the command in there. See docs/vcan.md.

Usage:  python3 python/servoloop/vcan.py [--count N] [--timeout S] [--mode M] -- CMD ARGS...
Stdlib only, Python 3.9+, so it works before the package is built or installed.
"""
from __future__ import annotations

import argparse
import glob
import os
import re
import shlex
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from typing import BinaryIO, Mapping, Optional, Sequence

DEFAULT_TIMEOUT_S = 900.0
DEFAULT_MEM = "512M"
DEFAULT_COUNT = 1
CAN_FD_MTU = 72
MODES = ("auto", "native", "uml")

EXIT_TIMEOUT = 124  # same codes as coreutils timeout(1)
EXIT_HARNESS = 125
EXIT_NOT_EXECUTABLE = 126
EXIT_NOT_FOUND = 127

ENV_MODE = "SERVOLOOP_VCAN_MODE"
ENV_IN_VCAN = "SERVOLOOP_IN_VCAN"
ENV_IFACES = "SERVOLOOP_VCAN_IFACES"
ENV_RUNTIME_DIR = "SERVOLOOP_RUNTIME_DIR"

UML_KERNEL = "linux.uml"
UML_MODULE_ROOT = "/usr/lib/uml/modules"
# Load order matters: each module needs the ones before it.
UML_MODULES = (
    "net/can/can.ko",
    "net/can/can-raw.ko",
    "drivers/net/can/dev/can-dev.ko",
    "drivers/net/can/vcan.ko",
)
# Guest tmpfs: the host's /run is hidden there, and nothing created in it outlives the guest.
GUEST_RUNTIME_DIR = "/run/servoloop"
# The guest's root is the host's "/", so the temp dir must not sit under a path the guest
# mounts over (/run, /dev, /proc, /sys); TMPDIR is therefore not honoured.
HOST_TMP_ROOT = "/tmp"
SYSTEM_PATH = "/usr/local/sbin:/usr/local/bin:/usr/sbin:/usr/bin:/sbin:/bin"

_POLL_S = 0.05
_GRACE_S = 2.0
_LOG_TAIL_CHARS = 4000
_MEM_RE = re.compile(r"[1-9][0-9]*[KMG]?")
_PREFIX = "servoloop-vcan: "


class HarnessError(Exception):
    """The harness itself failed (not CMD); reported with exit status 125."""


class _Terminated(Exception):
    """SIGTERM/SIGHUP: unwinds through the same cleanup as KeyboardInterrupt."""

    def __init__(self, signum: int) -> None:
        super().__init__(signum)
        self.signum = signum


def _log(msg: str) -> None:
    print(_PREFIX + msg, file=sys.stderr, flush=True)


def iface_names(count: int) -> list[str]:
    """Names of the interfaces a run with `count` interfaces provides."""
    return [f"vcan{i}" for i in range(count)]


def _which(name: str) -> Optional[str]:
    # sbin is often missing from a non-root PATH, but ip/insmod/modprobe live there.
    path = os.environ.get("PATH", "") + os.pathsep + SYSTEM_PATH
    return shutil.which(name, path=path)


def _iface_exists(name: str) -> bool:
    return os.path.exists(f"/sys/class/net/{name}")


def _read_sys(name: str, attr: str) -> str:
    try:
        with open(f"/sys/class/net/{name}/{attr}") as f:
            return f.read().strip()
    except OSError:
        return ""


def _exit_status(returncode: int) -> int:
    """Shell convention: death by signal N is 128+N."""
    return 128 - returncode if returncode < 0 else returncode


def _cmd_env(base: Mapping[str, str], kind: str, names: Sequence[str],
             runtime_dir: str) -> dict[str, str]:
    env = dict(base)
    env[ENV_IN_VCAN] = kind
    env[ENV_IFACES] = ",".join(names)
    env[ENV_RUNTIME_DIR] = runtime_dir
    return env


def _flush_std() -> None:
    # Children write to the same fds; keep our own buffered output ahead of theirs.
    for stream in (sys.stdout, sys.stderr):
        try:
            stream.flush()
        except (AttributeError, ValueError):
            pass


def _stop(proc: subprocess.Popen, *, term_group: bool) -> None:
    """SIGTERM first, SIGKILL to the whole session after a grace period, then reap.

    UML answers SIGTERM to its main process by exiting and reaping its helper processes;
    SIGKILL would leave them as zombies for the host's init. A native CMD gets the chance to
    clean up. Whatever CMD left running after it exited is killed, as a guest halt would.
    """
    if proc.poll() is None:
        _signal(proc.pid, signal.SIGTERM, term_group)
        try:
            proc.wait(timeout=_GRACE_S)
        except subprocess.TimeoutExpired:
            pass
    _signal(proc.pid, signal.SIGKILL, True)
    proc.wait()


def _signal(pid: int, signum: int, group: bool) -> None:
    try:
        if group:
            os.killpg(pid, signum)
        else:
            os.kill(pid, signum)
    except (ProcessLookupError, PermissionError):
        pass


def _wait(proc: subprocess.Popen, timeout_s: float, pump=lambda: None) -> bool:
    """Wait for proc, calling pump() about every 50 ms; True if timeout_s expired first."""
    deadline = time.monotonic() + timeout_s
    while True:
        pump()
        remaining = deadline - time.monotonic()
        if remaining <= 0:
            return True
        try:
            proc.wait(timeout=min(_POLL_S, remaining))
        except subprocess.TimeoutExpired:
            continue
        pump()
        return False


def _spawn(cmd: Sequence[str], **kwargs) -> subprocess.Popen:
    # Own session, so a timeout can kill everything CMD started. Like timeout(1), this takes
    # CMD off the terminal's foreground group; stdin is /dev/null in both modes anyway.
    _flush_std()
    return subprocess.Popen(list(cmd), stdin=subprocess.DEVNULL, start_new_session=True,
                            **kwargs)


def _report_timeout(timeout_s: float, what: str) -> int:
    _log(f"timeout after {timeout_s:g} s: killed {what}")
    return EXIT_TIMEOUT


def _run_local(cmd: Sequence[str], env: Mapping[str, str], cwd: str, timeout_s: float) -> int:
    """Run CMD on this kernel; used in native mode and when already inside a harness."""
    try:
        proc = _spawn(cmd, env=dict(env), cwd=cwd)
    except FileNotFoundError as e:  # the command, or cwd
        _log(f"cannot run {cmd[0]}: {e}")
        return EXIT_NOT_FOUND
    except PermissionError as e:
        _log(f"cannot run {cmd[0]}: {e}")
        return EXIT_NOT_EXECUTABLE
    try:
        if _wait(proc, timeout_s):
            return _report_timeout(timeout_s, "the command")
        return _exit_status(proc.returncode)
    finally:
        _stop(proc, term_group=True)


# ---------------------------------------------------------------------------------------------
# Native mode


def _privilege_prefix() -> Optional[list[str]]:
    """[] as root, ["sudo", "-n"] with passwordless sudo, else None."""
    if os.geteuid() == 0:
        return []
    sudo = _which("sudo")
    if sudo and subprocess.run([sudo, "-n", "true"], stdin=subprocess.DEVNULL,
                               capture_output=True).returncode == 0:
        return [sudo, "-n"]
    return None


class _Ip:
    """Runs `ip` with the privileges needed to change links."""

    def __init__(self, priv: list[str], ip: str, verbose: bool) -> None:
        self._argv = [*priv, ip]
        self._verbose = verbose

    def __call__(self, *args: str) -> None:
        if self._verbose:
            _log("native: ip " + " ".join(args))
        r = subprocess.run([*self._argv, *args], stdin=subprocess.DEVNULL,
                           capture_output=True, text=True)
        if r.returncode != 0:
            raise HarnessError(f"native: 'ip {' '.join(args)}' failed: {r.stderr.strip()}")


def _fix_existing(ip: Optional[_Ip], name: str) -> None:
    """Reused interface: make it CAN FD and up if it is not; warn when that is impossible."""
    up = int(_read_sys(name, "flags") or "0", 16) & 1
    if _read_sys(name, "mtu") == str(CAN_FD_MTU) and up:
        return
    try:
        if ip is None:
            raise HarnessError("no privileges to change it")
        ip("link", "set", name, "mtu", str(CAN_FD_MTU))
        ip("link", "set", "up", name)
    except HarnessError as e:
        _log(f"warning: reusing {name} as it is (mtu {_read_sys(name, 'mtu')}): {e}")


def _native_setup(names: Sequence[str], verbose: bool) -> tuple[list[str], Optional[_Ip]]:
    """Create the missing interfaces; returns (created names, ip runner for teardown)."""
    ip_path = _which("ip")
    if ip_path is None:
        raise HarnessError("native: 'ip' not found (apt-get install iproute2)")
    priv = _privilege_prefix()
    ip = None if priv is None else _Ip(priv, ip_path, verbose)
    missing = [n for n in names if not _iface_exists(n)]
    for name in names:
        if name not in missing:
            _fix_existing(ip, name)
    if not missing:
        return [], ip
    if ip is None:
        raise HarnessError("native: creating vcan interfaces needs root or passwordless sudo")
    modprobe = _which("modprobe")
    if modprobe:  # failure is fine: vcan may be built in; 'ip link add' below is the real test
        subprocess.run([*priv, modprobe, "vcan"], stdin=subprocess.DEVNULL, capture_output=True)
    created: list[str] = []
    try:
        for name in missing:
            ip("link", "add", "dev", name, "type", "vcan")
            created.append(name)
            ip("link", "set", name, "mtu", str(CAN_FD_MTU))
            ip("link", "set", "up", name)
    except BaseException:
        _native_teardown(ip, created)
        raise
    return created, ip


def _native_teardown(ip: Optional[_Ip], created: Sequence[str]) -> None:
    for name in created:
        try:
            ip("link", "delete", "dev", name)  # type: ignore[misc]
        except HarnessError as e:
            _log(f"warning: {e}")


def _run_native(cmd: Sequence[str], o: argparse.Namespace) -> int:
    names = iface_names(o.count)
    created, ip = _native_setup(names, o.verbose)
    runtime_dir = tempfile.mkdtemp(prefix="servoloop-vcan-run-")
    try:
        env = _cmd_env(o.env, "native", names, runtime_dir)
        if o.verbose:
            _log(f"native: {', '.join(names)} ready (created: {', '.join(created) or 'none'})")
        return _run_local(cmd, env, o.cwd, o.timeout)
    finally:
        shutil.rmtree(runtime_dir, ignore_errors=True)
        _native_teardown(ip, created)


# ---------------------------------------------------------------------------------------------
# UML mode


def uml_missing() -> list[str]:
    """What UML mode lacks on this host, each with the package that provides it; [] if ready."""
    missing = []
    if _which(UML_KERNEL) is None:
        missing.append(f"{UML_KERNEL} (apt-get install user-mode-linux)")
    elif not glob.glob(os.path.join(UML_MODULE_ROOT, "*", "kernel", UML_MODULES[-1])):
        missing.append(f"vcan.ko under {UML_MODULE_ROOT} (apt-get install user-mode-linux)")
    for tool, package in (("insmod", "kmod"), ("ip", "iproute2")):
        if _which(tool) is None:
            missing.append(f"{tool} (apt-get install {package})")
    return missing


class _Paths:
    """Files shared between host and guest (the guest sees the same paths via hostfs)."""

    def __init__(self, tmp: str) -> None:
        self.tmp = tmp
        self.init = os.path.join(tmp, "init.sh")
        self.out = os.path.join(tmp, "stdout")
        self.err = os.path.join(tmp, "stderr")
        self.status = os.path.join(tmp, "status")
        self.setup_log = os.path.join(tmp, "setup.log")
        self.console_log = os.path.join(tmp, "console.log")


def guest_init_script(cmd: Sequence[str], env: Mapping[str, str], cwd: str,
                      names: Sequence[str], paths: _Paths) -> str:
    """The guest's PID 1: mounts, loads CAN modules, creates interfaces, runs CMD, halts."""
    q = shlex.quote
    mods = " ".join(UML_MODULES)
    links = "\n".join(
        f"ip link add dev {n} type vcan && ip link set {n} mtu {CAN_FD_MTU} "
        f"&& ip link set up {n} || fail 'creating {n}'" for n in names)
    # env -i + assignments reproduces the caller's environment exactly, including names the
    # shell could not export (e.g. BASH_FUNC_x%%), without leaking init's own variables.
    assignments = " ".join(q(f"{k}={v}") for k, v in sorted(env.items())
                           if k and "=" not in k)
    command = " ".join(q(a) for a in cmd)
    return f"""#!/bin/sh
# Generated by servoloop vcan.py; runs as PID 1 of a throwaway User-Mode Linux guest.
exec >{q(paths.setup_log)} 2>&1
PATH={SYSTEM_PATH}
export PATH
halt_now() {{
  sync
  # systemctl's halt needs -f twice to skip PID-1 systemd; sysrq is the last resort. If all
  # fail, init exits, the kernel panics and UML exits anyway.
  halt -f -f || poweroff -f || echo o >/proc/sysrq-trigger
  sleep 10
  exit 1
}}
fail() {{ echo "servoloop-vcan guest: $*"; halt_now; }}
mount -t proc proc /proc || fail 'mount /proc'
mount -t sysfs sysfs /sys || fail 'mount /sys'
mount -t tmpfs -o mode=0755 tmpfs /run || fail 'mount /run'
mkdir -p /dev/shm && mount -t tmpfs -o mode=1777 tmpfs /dev/shm || fail 'mount /dev/shm'
mkdir -p {q(GUEST_RUNTIME_DIR)} || fail 'mkdir {GUEST_RUNTIME_DIR}'
ip link set lo up || fail 'lo up'
mods=/usr/lib/uml/modules/$(uname -r)/kernel
for m in {mods}; do insmod "$mods/$m" || fail "insmod $m"; done
{links}
cd {q(cwd)} || fail 'cd {cwd}'
echo "servoloop-vcan guest: running command"
env -i {assignments} {command} </dev/null >{q(paths.out)} 2>{q(paths.err)}
echo $? >{q(paths.status)}.tmp && mv {q(paths.status)}.tmp {q(paths.status)}
halt_now
"""


def uml_argv(kernel: str, init: str, mem: str, uml_dir: str, verbose: bool) -> list[str]:
    """Kernel command line: hostfs root, consoles to fd 1 (a log file), nothing on a tty."""
    argv = [kernel, f"mem={mem}", "rootfstype=hostfs", "rw", f"init={init}",
            "con=null", "con0=null,fd:1", "ssl=null",
            # mconsole/pid files go to the temp dir so a killed guest leaves nothing in ~/.uml.
            f"uml_dir={uml_dir}", f"umid=servoloop-vcan-{os.getpid()}"]
    if not verbose:
        argv.append("quiet")
    return argv


def _binary_sink(stream) -> BinaryIO:
    buf = getattr(stream, "buffer", None)
    if buf is not None:
        return buf

    class _Text:  # e.g. a StringIO put in place of sys.stdout by a test runner
        def write(self, data: bytes) -> None:
            stream.write(data.decode(errors="replace"))

        def flush(self) -> None:
            stream.flush()

    return _Text()  # type: ignore[return-value]


class _Tail:
    """tail -f of one file into a stream; hostfs writes through, so data shows up live."""

    def __init__(self, path: str, stream) -> None:
        self._file = open(path, "rb")
        self._sink = _binary_sink(stream)

    def pump(self) -> None:
        wrote = False
        while True:
            chunk = self._file.read(1 << 16)
            if not chunk:
                break
            self._sink.write(chunk)
            wrote = True
        if wrote:
            self._sink.flush()

    def close(self) -> None:
        self._file.close()


def _read_tail(path: str) -> str:
    try:
        with open(path, errors="replace") as f:
            text = f.read()
    except OSError:
        return "(missing)\n"
    return text[-_LOG_TAIL_CHARS:] if text else "(empty)\n"


def _show_logs(paths: _Paths) -> None:
    for title, path in (("guest setup log", paths.setup_log),
                        ("guest console log", paths.console_log)):
        print(f"----- {title} ({path}) -----\n{_read_tail(path)}", file=sys.stderr, end="")
    print("-----", file=sys.stderr, flush=True)


def _read_status(paths: _Paths) -> Optional[int]:
    try:
        with open(paths.status) as f:
            return int(f.read().strip())
    except (OSError, ValueError):
        return None


def _boot_guest(argv: list[str], paths: _Paths, timeout_s: float) -> Optional[int]:
    """Run the guest while streaming CMD's output; returns UML's exit code, None on timeout."""
    for path in (paths.out, paths.err):
        open(path, "wb").close()  # exist before the tails open them
    tails = [_Tail(paths.out, sys.stdout), _Tail(paths.err, sys.stderr)]
    try:
        with open(paths.console_log, "wb") as console:
            proc = _spawn(argv, stdout=console, stderr=subprocess.STDOUT)
        try:
            timed_out = _wait(proc, timeout_s, lambda: [t.pump() for t in tails])
        finally:
            _stop(proc, term_group=False)
        return None if timed_out else proc.returncode
    finally:
        for t in tails:
            t.pump()
            t.close()


def _run_uml(cmd: Sequence[str], o: argparse.Namespace) -> int:
    missing = uml_missing()
    if missing:
        raise HarnessError("uml: missing " + ", ".join(missing))
    names = iface_names(o.count)
    paths = _Paths(tempfile.mkdtemp(prefix="servoloop-vcan-", dir=HOST_TMP_ROOT))
    try:
        env = _cmd_env(o.env, "uml", names, GUEST_RUNTIME_DIR)
        with open(paths.init, "w") as f:
            f.write(guest_init_script(cmd, env, o.cwd, names, paths))
        os.chmod(paths.init, 0o755)
        argv = uml_argv(_which(UML_KERNEL) or UML_KERNEL, paths.init, o.mem, paths.tmp,
                        o.verbose)
        if o.verbose:
            _log("uml: " + " ".join(shlex.quote(a) for a in argv))
        started = time.monotonic()
        uml_rc = _boot_guest(argv, paths, o.timeout)
        if o.verbose:
            _log(f"uml: guest ran {time.monotonic() - started:.2f} s, linux.uml exit {uml_rc}")
            _show_logs(paths)
        if uml_rc is None:
            return _report_timeout(o.timeout, "the UML guest")
        status = _read_status(paths)
        if status is None:
            if not o.verbose:
                _show_logs(paths)
            raise HarnessError(f"uml: the guest wrote no exit status (linux.uml exit {uml_rc}); "
                               "see the logs above")
        return status
    finally:
        shutil.rmtree(paths.tmp, ignore_errors=True)


# ---------------------------------------------------------------------------------------------
# Entry points


def _already_inside(env: Mapping[str, str], names: Sequence[str]) -> bool:
    return bool(env.get(ENV_IN_VCAN)) and all(_iface_exists(n) for n in names)


def _dispatch(cmd: Sequence[str], o: argparse.Namespace) -> int:
    names = iface_names(o.count)
    if _already_inside(o.env, names):
        return _run_local(cmd, o.env, o.cwd, o.timeout)
    if o.mode == "native":
        return _run_native(cmd, o)
    if o.mode == "uml":
        return _run_uml(cmd, o)
    try:
        return _run_native(cmd, o)
    except HarnessError as native_error:
        if o.verbose:
            _log(f"auto: {native_error}; trying UML")
        if uml_missing():
            raise HarnessError(f"no way to get vcan interfaces here.\n  {native_error}\n"
                               f"  uml: missing {', '.join(uml_missing())}") from None
        return _run_uml(cmd, o)


def has_vcan(names: Sequence[str]) -> bool:
    """True when every named interface already exists here (inside the harness, or native)."""
    return all(_iface_exists(n) for n in names)


def run(cmd: Sequence[str], *, count: int = DEFAULT_COUNT, timeout: float = DEFAULT_TIMEOUT_S,
        env: Optional[Mapping[str, str]] = None, cwd: Optional[str] = None,
        mode: Optional[str] = None, mem: str = DEFAULT_MEM, verbose: bool = False) -> int:
    """Run cmd with vcan0..vcan{count-1} available; returns its exit status.

    124: timeout [s] expired (boot included); 125: harness error (message on stderr).
    mode None means $SERVOLOOP_VCAN_MODE, else "auto".
    """
    env = dict(os.environ if env is None else env)
    o = argparse.Namespace(count=count, timeout=timeout, env=env, mem=mem, verbose=verbose,
                           cwd=os.path.abspath(cwd or os.getcwd()),
                           mode=mode or env.get(ENV_MODE) or "auto")
    try:
        if not cmd:
            raise HarnessError("no command given")
        if o.mode not in MODES:
            raise HarnessError(f"mode {o.mode!r} is not one of {', '.join(MODES)}")
        if count < 1:
            raise HarnessError(f"count must be >= 1, got {count}")
        if not timeout > 0:
            raise HarnessError(f"timeout must be > 0 s, got {timeout}")
        if not _MEM_RE.fullmatch(mem):
            raise HarnessError(f"mem {mem!r} is not like 512M (digits + optional K/M/G)")
        return _dispatch(cmd, o)
    except HarnessError as e:
        _log(str(e))
        return EXIT_HARNESS


def _parser(prog: Optional[str]) -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog=prog, usage="%(prog)s [options] -- CMD [ARGS...]",
        description="Run CMD where SocketCAN vcan interfaces vcan0.. (CAN FD, mtu 72) exist: "
                    "natively if the kernel has vcan, else in a User-Mode Linux guest. "
                    "Exits with CMD's status; 124 on timeout, 125 on harness errors.")
    p.add_argument("--count", type=int, default=DEFAULT_COUNT,
                   help="number of interfaces, vcan0..vcan{N-1} (default %(default)s)")
    p.add_argument("--timeout", type=float, default=DEFAULT_TIMEOUT_S, metavar="SECONDS",
                   help="kill everything after this long, boot included (default %(default)g)")
    p.add_argument("--mode", choices=MODES, default=None,
                   help=f"default: ${ENV_MODE}, else auto (native if possible, else uml)")
    p.add_argument("--mem", default=DEFAULT_MEM, help="UML guest memory (default %(default)s)")
    p.add_argument("--verbose", action="store_true",
                   help="log harness steps and show the guest's kernel console afterwards")
    p.add_argument("cmd", nargs=argparse.REMAINDER, help=argparse.SUPPRESS)
    return p


def _raise_terminated(signum: int, _frame) -> None:
    raise _Terminated(signum)


def main(argv: Optional[Sequence[str]] = None, prog: Optional[str] = None) -> int:
    """CLI entry point (also `servoloop vcan`); returns the exit status."""
    argv = list(sys.argv[1:] if argv is None else argv)
    parser = _parser(prog)
    cmd: Optional[list[str]] = None
    if "--" in argv:  # the first "--" is ours; everything after it belongs to CMD verbatim
        split = argv.index("--")
        argv, cmd = argv[:split], argv[split + 1:]
    o = parser.parse_args(argv)
    if cmd is None:
        cmd = o.cmd
    elif o.cmd:
        parser.error(f"unexpected arguments before '--': {' '.join(o.cmd)}")
    if not cmd:
        parser.error("no command given (usage: ... -- CMD [ARGS...])")
    for signum in (signal.SIGTERM, signal.SIGHUP):
        signal.signal(signum, _raise_terminated)
    try:
        return run(cmd, count=o.count, timeout=o.timeout, mode=o.mode, mem=o.mem,
                   verbose=o.verbose)
    except KeyboardInterrupt:
        _log("interrupted")
        return 128 + signal.SIGINT
    except _Terminated as e:
        _log(f"terminated by signal {e.signum}")
        return 128 + e.signum


if __name__ == "__main__":
    sys.exit(main())
