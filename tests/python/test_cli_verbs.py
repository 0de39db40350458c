"""Every verb of every tool against docs/cli.md: --help, --version, --json (results and errors as
JSON), and the documented exit statuses, from the installed executables as real processes. Bad
input names the file or socket and the real cause (ENOENT, EACCES, ECONNREFUSED)."""

from __future__ import annotations

import json
import os
import re
import socket
import subprocess
import tempfile
import time
from pathlib import Path

import pytest

from servoloop import client
from servoloop.demo import tool_path, wait_for_output

REPO = Path(__file__).resolve().parents[2]
EXAMPLES = REPO / "examples"
CONFIGS = REPO / "tests" / "data" / "configs"


def parser_verbs() -> list[str]:
    """The verbs `servoloop` has: its parser's subcommands."""
    import argparse

    from servoloop import cli

    sub = next(a for a in cli.build_parser()._actions if isinstance(a, argparse._SubParsersAction))
    return list(sub.choices)


def documented_verbs() -> list[str]:
    """docs/cli.md's verb table: the first word of each `verb ...` cell."""
    section = (REPO / "docs" / "cli.md").read_text().split("## `servoloop` verbs", 1)[1].split("\n## ", 1)[0]
    return re.findall(r"^\| `([a-z]+)[^`]*` \|", section, re.M)


VERBS = parser_verbs()
TOOLS = ["servoloop", "servoloopd", "servoloop-sim"]
NOBODY = 65534

# (tool, code) pairs of the table that no test here provokes, and why.
NOT_PROVOKED = {
    ("servoloopd", 4): "needs a control thread that stops cycling",
    ("servoloop", 124): "the vcan harness's timeout: a run that outlasts it",
}
seen_codes: set[tuple[str, int]] = set()


def documented_codes() -> dict[tuple[str, int], str]:
    """docs/cli.md's exit-status table: (tool, code) -> meaning."""
    rows = re.findall(r"^\| `([\w-]+)` \| (\d+) \| (.+) \|$", (REPO / "docs" / "cli.md").read_text(), re.M)
    return {(tool, int(code)): meaning for tool, code, meaning in rows}


def run(tool: str, *argv: str, env: dict | None = None, wrap: tuple[str, ...] = (),
        timeout: float = 60) -> subprocess.CompletedProcess:
    """Run an installed tool (under the command `wrap`, if any); record its (tool, exit status)
    for the table check."""
    proc = subprocess.run([*wrap, tool_path(tool), *argv], capture_output=True, text=True, timeout=timeout,
                          env=None if env is None else {**os.environ, **env})
    seen_codes.add((tool, proc.returncode))
    assert (tool, proc.returncode) in documented_codes(), (tool, argv, proc.returncode, proc.stderr)
    return proc


def json_error(proc: subprocess.CompletedProcess, code: int) -> str:
    """The one JSON error document on stdout of a failed --json run; returns its message."""
    assert proc.returncode == code, (proc.returncode, proc.stdout, proc.stderr)
    doc = json.loads(proc.stdout)
    assert set(doc) == {"error", "code"} and doc["code"] == code, doc
    return doc["error"]


def project_version() -> str:
    return re.search(r"project\(servoloop VERSION ([0-9.]+)", (REPO / "CMakeLists.txt").read_text()).group(1)


# --- --help, --version, colour ------------------------------------------------------------

def test_every_verb_is_documented():
    assert sorted(documented_verbs()) == sorted(VERBS), (documented_verbs(), VERBS)
    assert {"check", "demo", "status", "set", "reset", "stop", "vcan"} <= set(VERBS)


def test_every_tool_and_verb_prints_its_version():
    version = project_version()  # one version: CMakeLists.txt's, read by pyproject.toml too
    for tool in TOOLS:
        proc = run(tool, "--version")
        assert proc.returncode == 0 and proc.stdout == f"{tool} {version}\n", (tool, proc.stdout, proc.stderr)
    for verb in VERBS:
        proc = run("servoloop", verb, "--version")
        assert proc.returncode == 0 and proc.stdout == f"servoloop {version}\n", (verb, proc.stdout, proc.stderr)


@pytest.mark.parametrize("argv", [["servoloop"], *(["servoloop", v] for v in VERBS), ["servoloopd"], ["servoloop-sim"]])
def test_help_exits_0_without_colour(argv):
    # FORCE_COLOR asks for colour; none of the tools has any, so NO_COLOR holds either way.
    for env in ({"FORCE_COLOR": "1"}, {"NO_COLOR": "1"}):
        proc = run(argv[0], *argv[1:], "--help", env=env)
        assert proc.returncode == 0, proc.stderr
        assert "usage:" in proc.stdout and "\x1b" not in proc.stdout + proc.stderr
    if argv[0] != "servoloop" or len(argv) == 1:
        assert "exit status" in proc.stdout  # the short form of the table


# --- usage errors: exit 2, as JSON with --json ---------------------------------------------

@pytest.mark.parametrize("argv", [
    ["frobnicate"],
    ["check"],
    ["demo", "--bogus"],
    ["status", "--bogus"],
    ["set", "joint1"],
    ["set", "joint1", "not-a-number"],
    ["reset", "extra"],
    ["stop", "--socket"],
    ["vcan", "--count", "many", "--", "true"],
    ["record"],
    ["record", "-o", "x.csv", "--decimation", "every"],
    ["status", "--watch", "--interval", "soon"],
])
def test_usage_errors_exit_2_and_are_json_with_json(argv):
    plain = run("servoloop", *argv)
    assert plain.returncode == 2 and plain.stdout == "" and "usage:" in plain.stderr, plain
    for where in (["--json", *argv], [*argv[:1], "--json", *argv[1:]]):
        message = json_error(run("servoloop", *where), 2)
        assert message.startswith("servoloop"), message


@pytest.mark.parametrize("tool, argv, needle", [
    ("servoloopd", ["--frobnicate"], "unknown option '--frobnicate'"),
    ("servoloopd", [], "--config FILE is required"),
    ("servoloop-sim", ["--bus", "vcan0", "--motor", "id=1,model=NOPE-1"], "NOPE-1"),
    ("servoloop-sim", ["--version=1"], "unknown option '--version=1'"),
])
def test_daemon_and_simulator_usage_errors_exit_2(tool, argv, needle):
    proc = run(tool, *argv)
    assert proc.returncode == 2 and needle in proc.stderr, proc.stderr


# --- check ---------------------------------------------------------------------------------

def test_check_takes_several_files_and_reports_each():
    files = sorted(str(p) for p in EXAMPLES.glob("*.toml"))
    assert len(files) >= 2
    proc = run("servoloop", "check", *files)
    assert proc.returncode == 0, proc.stderr
    for f in files:
        assert f"{f}: valid" in proc.stdout
    docs = json.loads(run("servoloop", "check", "--json", *files).stdout)
    assert [d["path"] for d in docs] == files and all("joints" in d and "bus_plans" in d for d in docs)
    single = json.loads(run("servoloop", "check", "--json", files[0]).stdout)
    assert single["path"] == files[0] and "warnings" in single


def test_check_of_a_missing_file_names_it_and_the_cause(tmp_path):
    missing = str(tmp_path / "nope.toml")
    good = str(EXAMPLES / "one_joint.toml")
    proc = run("servoloop", "check", good, missing)
    assert proc.returncode == 2 and f"{good}: valid" in proc.stdout
    assert missing in proc.stderr and "No such file or directory" in proc.stderr, proc.stderr
    docs = json.loads(run("servoloop", "check", "--json", good, missing).stdout)
    assert docs[0]["path"] == good and "error" not in docs[0]
    assert docs[1]["path"] == missing and docs[1]["code"] == 2 and "No such file or directory" in docs[1]["error"]
    for tool_argv in (["servoloop", "check", "--json", missing], ["servoloopd", "--check", "--config", missing]):
        proc = run(*tool_argv)
        assert proc.returncode == 2 and missing in proc.stdout + proc.stderr, proc


def test_check_of_an_unreadable_file_names_it_and_eacces(tmp_path):
    unreadable = tmp_path / "secret.toml"
    unreadable.write_text((EXAMPLES / "one_joint.toml").read_text())
    unreadable.chmod(0o000)
    wrap = NO_DAC_OVERRIDE if os.geteuid() == 0 else ()
    doc = json.loads(run("servoloop", "check", "--json", str(unreadable), wrap=wrap).stdout)
    assert doc["code"] == 2 and doc["path"] == str(unreadable), doc
    assert doc["error"].startswith(f"{unreadable}:") and "Permission denied" in doc["error"], doc
    proc = run("servoloopd", "--check", "--config", str(unreadable), wrap=wrap)
    assert proc.returncode == 2 and f"{unreadable}:" in proc.stderr and "Permission denied" in proc.stderr, proc.stderr
    doc = json.loads(run("servoloop", "check", "--json", str(tmp_path)).stdout)
    assert doc["code"] == 2 and "is a directory" in doc["error"], doc


def test_check_of_an_invalid_file_is_2_with_its_location():
    bad = str(CONFIGS / "invalid_unknown_keys.toml")
    doc = json.loads(run("servoloop", "check", "--json", bad).stdout)
    assert doc["code"] == 2 and doc["path"] == bad and f"{bad}:" in doc["error"] and "rate_hz" in doc["error"]


def warned_config(tmp_path: Path) -> Path:
    """examples/one_joint.toml with overrun_limit = 0 (legal, warned) and its socket in tmp_path."""
    text = (EXAMPLES / "one_joint.toml").read_text()
    text = re.sub(r"^overrun_limit = 10 ", "overrun_limit = 0 ", text, count=1, flags=re.M)
    text = text.replace('# path = "/run/servoloop/servoloopd.sock"', f'path = "{tmp_path / "d.sock"}"')
    assert "overrun_limit = 0 " in text and str(tmp_path) in text
    path = tmp_path / "warned.toml"
    path.write_text(text)
    return path


def test_warnings_are_printed_by_check_daemon_check_and_json(tmp_path):
    path = warned_config(tmp_path)
    proc = run("servoloop", "check", str(path))
    assert proc.returncode == 0 and "warning:" in proc.stderr and "overrun_limit" in proc.stderr, proc.stderr
    proc = run("servoloop", "check", "--json", str(path))
    assert proc.returncode == 0 and "overrun_limit" in proc.stderr
    assert any("overrun_limit" in w for w in json.loads(proc.stdout)["warnings"])
    proc = run("servoloopd", "--check", "--config", str(path))
    assert proc.returncode == 0 and "servoloopd: warning:" in proc.stderr and "overrun_limit" in proc.stderr


# --- the daemon verbs without a daemon: exit 3, the path and errno named ---------------------

@pytest.mark.parametrize("verb", ["status", "reset", "stop", "set"])
def test_no_socket_is_3_naming_path_and_enoent(tmp_path, verb):
    path = str(tmp_path / "none.sock")
    extra = ["j1", "0.5"] if verb == "set" else []
    proc = run("servoloop", verb, *extra, "--socket", path)
    assert proc.returncode == 3 and proc.stdout == "", proc
    assert path in proc.stderr and "(ENOENT)" in proc.stderr and "cannot reach servoloopd" in proc.stderr
    message = json_error(run("servoloop", verb, *extra, "--socket", path, "--json"), 3)
    assert path in message and "(ENOENT)" in message


@pytest.mark.parametrize("argv", [["record", "-o", "out.csv"], ["status", "--watch"]])
def test_record_and_watch_without_a_daemon_are_3_naming_path_and_enoent(tmp_path, argv):
    path = str(tmp_path / "none.sock")
    argv = [a if a != "out.csv" else str(tmp_path / a) for a in argv]
    proc = run("servoloop", *argv, "--socket", path)
    assert proc.returncode == 3 and path in proc.stderr and "(ENOENT)" in proc.stderr, proc
    if argv[0] == "record":
        message = json_error(run("servoloop", *argv, "--socket", path, "--json"), 3)
        assert path in message and "(ENOENT)" in message
    else:  # a live terminal view has no JSON form: asking for one is a usage error, said in JSON
        assert "--watch is a live view" in json_error(run("servoloop", *argv, "--socket", path, "--json"), 2)


def test_default_socket_follows_runtime_dir(tmp_path):
    message = json_error(run("servoloop", "--json", "status", env={"SERVOLOOP_RUNTIME_DIR": str(tmp_path)}), 3)
    assert str(tmp_path / "servoloopd.sock") in message


def test_stale_socket_is_econnrefused(tmp_path):
    path = tmp_path / "stale.sock"
    with socket.socket(socket.AF_UNIX) as s:
        s.bind(str(path))  # bound, never listening: what a daemon that died leaves
    message = json_error(run("servoloop", "status", "--json", "--socket", str(path)), 3)
    assert str(path) in message and "(ECONNREFUSED)" in message


# root passes any file mode by CAP_DAC_OVERRIDE: its client runs without that capability.
NO_DAC_OVERRIDE = ("setpriv", "--bounding-set=-dac_override,-dac_read_search",
                   "--inh-caps=-dac_override,-dac_read_search")


def test_socket_without_permission_is_eacces(tmp_path):
    path = tmp_path / "d.sock"
    with socket.socket(socket.AF_UNIX) as s:
        s.bind(str(path))
        s.listen(1)
        path.chmod(0o000)  # a listening daemon's socket that admits nobody
        wrap = NO_DAC_OVERRIDE if os.geteuid() == 0 else ()
        message = json_error(run("servoloop", "status", "--json", "--socket", str(path), wrap=wrap), 3)
    assert str(path) in message and "(EACCES)" in message, message


def test_python_client_errors_are_servoloop_errors(tmp_path):
    import servoloop
    from servoloop import _core

    path = str(tmp_path / "none.sock")
    with pytest.raises(client.DaemonConnectionError) as info:
        client.Client(path)
    assert isinstance(info.value, servoloop.Error) and isinstance(info.value, ConnectionError)
    assert info.value.path == path and info.value.errno == 2 and path in str(info.value)
    assert issubclass(client.DaemonError, servoloop.Error)
    assert issubclass(client.DaemonTimeoutError, _core.TimeoutError)
    assert issubclass(client.DaemonTimeoutError, TimeoutError)
    with socket.socket(socket.AF_UNIX) as s:  # accepts (the backlog) and never answers
        s.bind(str(tmp_path / "mute.sock"))
        s.listen(1)
        with client.Client(str(tmp_path / "mute.sock"), timeout=0.2) as c, pytest.raises(TimeoutError) as t:
            c.status()
    assert isinstance(t.value, _core.TimeoutError) and "mute.sock" in str(t.value)


# --- against a running daemon ---------------------------------------------------------------

@pytest.fixture(scope="module")
def daemon(tmp_path_factory):
    """servoloopd --simulate on examples/one_joint.toml (warned), its socket in a temp folder."""
    tmp = tmp_path_factory.mktemp("cli-daemon")
    config = warned_config(tmp)
    proc = subprocess.Popen([tool_path("servoloopd"), "--config", str(config), "--simulate"],
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    try:
        started = wait_for_output(proc, "servoloopd: running", 30)
        client.wait_for_socket(str(tmp / "d.sock"), timeout=30, proc=proc)
        yield str(tmp / "d.sock"), started, proc
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()


def test_daemon_prints_warnings_at_start(daemon):
    _, started, _ = daemon
    assert "servoloopd: warning:" in started and "overrun_limit" in started, started


def setpoint_reached(c: client.Client, value: float, within_s: float = 10.0) -> bool:
    """The status reports the setpoint the control loop applied, a cycle or more after the
    reply to `set`: poll for it (a generous bound, not a timing check)."""
    deadline = time.monotonic() + within_s
    while time.monotonic() < deadline:
        if c.status()["joints"][0]["setpoint"] == pytest.approx(value):
            return True
        time.sleep(0.01)
    return False


def test_daemon_verbs_json_and_plain(daemon):
    sock, _, _ = daemon
    status = json.loads(run("servoloop", "status", "--json", "--socket", sock).stdout)
    assert status["ok"] is True and [j["name"] for j in status["joints"]] == ["shoulder"]
    plain = run("servoloop", "status", "--socket", sock)
    assert plain.returncode == 0 and "shoulder" in plain.stdout
    reply = json.loads(run("servoloop", "--json", "set", "shoulder", "0.25", "--velocity", "0.1", "--socket", sock).stdout)
    assert reply["ok"] is True
    with client.Client(sock) as c:
        assert setpoint_reached(c, 0.25)
        with pytest.warns(DeprecationWarning, match="set_setpoint"):
            c.set_position("shoulder", 0.2)
        assert setpoint_reached(c, 0.2)
    # refused by the daemon: exit 1, the daemon's reason
    message = json_error(run("servoloop", "set", "elbow", "0.1", "--json", "--socket", sock), 1)
    assert "elbow" in message
    refused = run("servoloop", "set", "shoulder", "99", "--socket", sock)
    assert refused.returncode == 1 and "shoulder" in refused.stderr, refused.stderr
    assert json.loads(run("servoloop", "reset", "--json", "--socket", sock).stdout)["ok"] is True
    plain = run("servoloop", "reset", "--socket", sock)
    assert plain.returncode == 0 and plain.stdout.startswith("servoloop reset: "), plain


def test_stop_ends_the_daemon_with_0(daemon):
    sock, _, proc = daemon
    assert json.loads(run("servoloop", "stop", "--json", "--socket", sock).stdout)["ok"] is True
    assert proc.wait(timeout=30) == 0
    seen_codes.add(("servoloopd", 0))


# --- start-up failures of the executables ---------------------------------------------------

def test_daemon_that_cannot_make_its_socket_folder_names_it_and_exits_3():
    """As a user who cannot create /run/servoloop (root runs it as nobody): the folder, the real
    cause (EACCES, not ENOENT), exit 3. Where a root run left /run/servoloop behind, its lock file
    in there is what nobody cannot open: the same folder and cause."""
    if os.geteuid() != 0 and os.access("/run", os.W_OK):
        pytest.skip("this user may create /run/servoloop")
    config = Path(tempfile.mkdtemp(prefix="servoloop-nobody-")) / "one_joint.toml"
    try:
        config.parent.chmod(0o755)
        config.write_text((EXAMPLES / "one_joint.toml").read_text())
        config.chmod(0o644)
        env = {k: v for k, v in os.environ.items() if k != "SERVOLOOP_RUNTIME_DIR"}
        proc = subprocess.run([tool_path("servoloopd"), "--config", str(config), "--simulate"], env=env,
                              capture_output=True, text=True, timeout=60,
                              user=NOBODY if os.geteuid() == 0 else None)
    finally:
        config.unlink()
        config.parent.rmdir()
    seen_codes.add(("servoloopd", proc.returncode))
    assert proc.returncode == 3, proc.stderr
    assert "/run/servoloop" in proc.stderr and "Permission denied" in proc.stderr, proc.stderr


def test_daemon_socket_in_a_missing_folder_is_3(tmp_path):
    blocker = tmp_path / "file"
    blocker.write_text("")
    proc = run("servoloopd", "--config", str(EXAMPLES / "one_joint.toml"), "--simulate",
               "--socket", str(blocker / "d.sock"))
    assert proc.returncode == 3 and str(blocker) in proc.stderr, proc.stderr


def test_simulator_on_a_missing_interface_is_1():
    proc = run("servoloop-sim", "--bus", "nosuchcan0", "--motor", "id=1", "--duration", "0.1")
    assert proc.returncode == 1 and "nosuchcan0" in proc.stderr, proc.stderr


def test_vcan_harness_failure_is_json_with_json():
    proc = run("servoloop", "vcan", "--json", "--mode", "native", "--", "true")
    if proc.returncode == 0:
        NOT_PROVOKED[("servoloop", 125)] = "this kernel has vcan: the native harness does not fail"
        pytest.skip("this kernel has vcan: the native harness cannot fail here")
    assert "vcan" in json_error(proc, 125)


def test_every_documented_status_is_provoked(request):
    """Runs last in this file: every (tool, code) of the table but NOT_PROVOKED was seen above."""
    if request.config.option.keyword or request.config.option.markexpr or any("::" in a for a in request.config.args):
        pytest.skip("only meaningful when every test of this file ran")
    missing = set(documented_codes()) - seen_codes - set(NOT_PROVOKED)
    assert not missing, f"documented but not provoked by a test: {sorted(missing)}"
