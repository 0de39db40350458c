"""The vcan harness, run for real (a UML guest boot, ~2 s each, on hosts without vcan).

The module is loaded from its file so these tests work with or without the package installed.
"""
import ast
import importlib.util
import os
import shutil
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
VCAN_PY = ROOT / "python" / "servoloop" / "vcan.py"
VCAN_RUN = ROOT / "tools" / "vcan-run"


def _load_vcan():
    spec = importlib.util.spec_from_file_location("servoloop_vcan_under_test", VCAN_PY)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


vcan = _load_vcan()

needs_vcan = pytest.mark.skipif(
    bool(vcan.uml_missing()) and not os.path.isdir("/sys/module/vcan"),
    reason="neither UML (" + ", ".join(vcan.uml_missing()) + ") nor a vcan kernel module")


def harness(*args, timeout=120, **kwargs):
    """Run vcan.py as a separate process, as users and CI do."""
    return subprocess.run([sys.executable, str(VCAN_PY), *args], capture_output=True,
                          text=True, timeout=timeout, **kwargs)


def python_in_vcan(script, *harness_args):
    return harness(*harness_args, "--", sys.executable, "-c", textwrap.dedent(script))


@needs_vcan
def test_exit_status_passes_through_the_wrapper():
    r = subprocess.run([str(VCAN_RUN), "--", "sh", "-c", "exit 7"], capture_output=True,
                       text=True, timeout=120)
    assert r.returncode == 7, r.stderr


@needs_vcan
def test_stdout_and_stderr_stay_separate_and_cwd_is_kept(capfd, tmp_path):
    status = vcan.run(["sh", "-c", "pwd; echo to-out; echo to-err >&2"], cwd=str(tmp_path))
    out, err = capfd.readouterr()
    assert status == 0
    assert out.splitlines() == [str(tmp_path), "to-out"]
    assert err.splitlines() == ["to-err"]


@needs_vcan
def test_count_2_gives_can_fd_interfaces_env_and_a_runtime_dir_for_unix_sockets():
    r = python_in_vcan("""
        import os, socket, subprocess, sys
        for name in ("vcan0", "vcan1"):
            with open(f"/sys/class/net/{name}/mtu") as f:
                print(name, f.read().strip())
        print(os.environ["SERVOLOOP_IN_VCAN"], os.environ["SERVOLOOP_VCAN_IFACES"])
        # The daemon's control socket lives here: a peer process must be able to connect.
        path = os.path.join(os.environ["SERVOLOOP_RUNTIME_DIR"], "probe.sock")
        server = socket.socket(socket.AF_UNIX)
        server.bind(path)
        server.listen(1)
        peer = subprocess.Popen([sys.executable, "-c",
            "import socket,sys; c=socket.socket(socket.AF_UNIX); c.connect(sys.argv[1]);"
            "c.sendall(b'ping')", path])
        server.settimeout(10)
        conn, _ = server.accept()
        print("unix", conn.recv(4).decode(), peer.wait())
        """, "--count", "2")
    assert r.returncode == 0, r.stderr
    lines = r.stdout.splitlines()
    assert lines[:2] == ["vcan0 72", "vcan1 72"]
    assert lines[2] in ("uml vcan0,vcan1", "native vcan0,vcan1")
    assert lines[3] == "unix ping 0"


@needs_vcan
def test_can_fd_frame_from_another_process_is_received():
    # cansend (can-utils) is an independent sender; a Python child is the fallback.
    sender = ("cansend vcan0 123##1" + "".join(f"{i:02X}" for i in range(12))
              if shutil.which("cansend") else "")
    r = python_in_vcan(f"""
        import socket, struct, subprocess, sys
        rx = socket.socket(socket.AF_CAN, socket.SOCK_RAW, socket.CAN_RAW)
        rx.setsockopt(socket.SOL_CAN_RAW, socket.CAN_RAW_FD_FRAMES, 1)
        rx.bind(("vcan0",))
        rx.settimeout(10)
        sender = {sender!r}
        if sender:
            subprocess.run(sender.split(), check=True)
        else:
            subprocess.run([sys.executable, "-c",
                "import socket, struct; s = socket.socket(socket.AF_CAN, socket.SOCK_RAW,"
                " socket.CAN_RAW); s.setsockopt(socket.SOL_CAN_RAW, socket.CAN_RAW_FD_FRAMES, 1);"
                " s.bind(('vcan0',)); s.send(struct.pack('=IBBxx64s', 0x123, 12, 1,"
                " bytes(range(12))))"], check=True)
        can_id, length, flags, data = struct.unpack("=IBBxx64s", rx.recv(72))
        print(hex(can_id), length, data[:length].hex())
        """)
    assert r.returncode == 0, r.stderr
    assert r.stdout.split() == ["0x123", "12", bytes(range(12)).hex()]


@needs_vcan
def test_timeout_kills_everything_and_returns_124():
    started = time.monotonic()
    r = harness("--timeout", "8", "--", "sh", "-c", "echo started; sleep 100")
    elapsed = time.monotonic() - started
    assert r.returncode == vcan.EXIT_TIMEOUT
    assert "started" in r.stdout
    assert "timeout" in r.stderr
    assert elapsed < 20


def test_harness_errors_return_125_without_booting(capfd):
    assert vcan.run(["true"], mode="bogus") == vcan.EXIT_HARNESS
    assert vcan.run(["true"], count=0) == vcan.EXIT_HARNESS
    assert "mode 'bogus'" in capfd.readouterr().err


def test_missing_tools_are_named_with_their_packages(monkeypatch, capfd):
    monkeypatch.setattr(vcan, "_which", lambda name: None)
    assert vcan.run(["true"], env={}) == vcan.EXIT_HARNESS
    err = capfd.readouterr().err
    assert "apt-get install user-mode-linux" in err
    assert "apt-get install kmod" in err


def test_cli_requires_a_command():
    with pytest.raises(SystemExit) as e:
        vcan.main(["--count", "2", "--"])
    assert e.value.code == 2


def test_guest_init_passes_tricky_arguments_and_environment_verbatim():
    args = ["a b", "'q'", "$HOME", "*", "-x", ""]
    env = {"WEIRD": "x'y\n$z", "BASH_FUNC_f%%": "() { :; }"}
    show = "import os, sys; print(repr((sys.argv[1:], dict(os.environ))))"
    script = vcan.guest_init_script([sys.executable, "-c", show, *args], env, "/", ["vcan0"],
                                    vcan._Paths("/tmp/x"))
    start = script.index("\nenv -i ") + 1
    command = script[start:script.index(" </dev/null", start)]  # without guest redirections
    out = subprocess.run(["sh", "-c", command], capture_output=True, text=True,
                         check=True).stdout
    seen_args, seen_env = ast.literal_eval(out)
    assert seen_args == args
    seen_env.pop("LC_CTYPE", None)  # Python's C-locale coercion may add it
    assert seen_env == env
