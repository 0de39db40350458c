"""The `servoloop` command line: check configs, run the demo, talk to the daemon, run on vcan.

Every verb takes --help, --version and --json; exit statuses are the table in docs/cli.md. With
--json a verb prints one JSON document on stdout, its result or, when it fails, {"error", "code"}.
"""

from __future__ import annotations

import argparse
import itertools
import json
import sys
from typing import Any, Callable

# Exit statuses (docs/cli.md): one meaning each, across the verbs.
EXIT_OK = 0
EXIT_FAILED = 1       # the daemon refused the request; the demo did not settle or its run failed
EXIT_USAGE = 2        # bad arguments, or a config file that is missing or invalid
EXIT_UNREACHABLE = 3  # no daemon answered on the socket (its path and the cause are named)


def version() -> str:
    """The package's version: CMakeLists.txt's, compiled into the core and read by pyproject.toml."""
    try:
        from ._core import __version__

        return __version__
    except ImportError:  # the pure-Python parts alone
        from importlib import metadata

        try:
            return metadata.version("servoloop")
        except metadata.PackageNotFoundError:
            return "unknown"


class CliError(Exception):
    """A verb failed: `message` for the user, `code` the exit status, `usage` the verb's usage
    line when the arguments were wrong (printed before the message, but not into the JSON)."""

    def __init__(self, message: str, code: int, usage: str = ""):
        super().__init__(message)
        self.code = code
        self.usage = usage


class _Parser(argparse.ArgumentParser):
    """An argparse parser whose usage errors are CliErrors, so that --json can print them as JSON."""

    def error(self, message: str):
        raise CliError(f"{self.prog}: {message}", EXIT_USAGE, usage=self.format_usage())


def _print_json(doc: Any) -> None:
    print(json.dumps(doc, indent=2))


# --- check --------------------------------------------------------------------------------

def _check_one(path: str, as_json: bool) -> tuple[int, Any]:
    """Check one file: (exit status, its JSON document); prints the human summary unless as_json."""
    from . import _core

    try:
        cfg = _core.load_config(path)
        plans = cfg.bus_plans()  # what each bus carries while running, as `servoloopd --check` plans it
    except _core.ConfigError as exc:
        if not as_json:
            print(exc, file=sys.stderr)
        return EXIT_USAGE, {"path": path, "error": str(exc), "code": EXIT_USAGE}
    for warning in cfg.warnings:  # legal, so still exit 0; on stderr with --json too
        print(f"warning: {warning}", file=sys.stderr)
    if not as_json:
        joints = ", ".join(f"{j.name} ({j.protocol} node {j.node_id} on {j.bus})" for j in cfg.joints)
        print(f"{path}: valid; {len(cfg.joints)} joint(s): {joints}; loop at {cfg.loop.rate_hz:g} Hz")
        print(cfg.bus_plan_table(), end="")
    return EXIT_OK, {"path": path, **cfg.to_dict(), "bus_plans": plans, "warnings": cfg.warnings}


def _cmd_check(args: argparse.Namespace) -> int:
    results = [_check_one(path, args.json) for path in args.config]
    if args.json:  # one file: its document; several: a list of them, in argument order
        _print_json(results[0][1] if len(results) == 1 else [doc for _, doc in results])
    return max(code for code, _ in results)


# --- demo ---------------------------------------------------------------------------------

def _cmd_demo(args: argparse.Namespace) -> int:
    from . import demo

    try:
        code, report = demo.main(args.out, inside=args.inside, quiet=args.json)
    except (OSError, RuntimeError) as exc:  # a tool missing, a process that did not come up
        raise CliError(f"servoloop demo: {exc}", EXIT_FAILED) from None
    if args.json and not args.inside:
        if report is None:
            raise CliError(f"servoloop demo: the run on vcan failed (exit {code})", code)
        _print_json(report)
    return code


# --- daemon verbs -------------------------------------------------------------------------

def _request(args: argparse.Namespace, call: Callable[[Any], dict]) -> dict:
    """call(client) against the daemon; its failures become CliErrors naming the socket."""
    from . import client

    try:
        with client.Client(args.socket) as c:
            return call(c)
    except (client.DaemonConnectionError, client.DaemonTimeoutError) as exc:
        raise CliError(f"servoloop {args.command}: {exc}", EXIT_UNREACHABLE) from None
    except client.DaemonError as exc:
        raise CliError(f"servoloop {args.command}: {exc}", EXIT_FAILED) from None
    except ValueError as exc:  # json: whatever listens there is not servoloopd
        raise CliError(f"servoloop {args.command}: what answers on {args.socket or client.default_socket_path()} "
                       f"is not servoloopd (not JSON: {exc})", EXIT_UNREACHABLE) from None


def _print_status(status: dict) -> None:
    fault = status["fault"]
    print(f"state {status['state']}  cycle {status['cycle']}  fault {fault['reason'] + ' (' + str(fault['joint']) + ')' if fault else 'none'}")
    for j in status["joints"]:
        print(f"  {j['name']:<12} setpoint {j['setpoint']:+.4f} rad  position {j['position']:+.4f} rad  "
              f"velocity {j['velocity']:+.3f} rad/s  torque {j['torque']:+.3f} N m  age {j['feedback_age_cycles']}")
    t = status["timing"]
    print(f"  wake latency mean {t['wake_latency']['mean_us']:.1f} us, p99 {t['wake_latency']['p99_us']:.1f} us, "
          f"max {t['wake_latency']['max_us']:.1f} us; overruns {t['overruns']}")


def _print_reset(reply: dict) -> None:
    cleared = reply.get("cleared")
    if cleared is None:
        print(f"servoloop reset: {reply.get('note', 'done')}")
        return
    where = cleared.get("joint") or cleared.get("bus") or "the loop"
    print(f"servoloop reset: cleared {cleared['reason']} ({where}); every drive enabled, holding where it is")


# verb -> (help, what it asks the client, how its reply reads without --json)
_DAEMON_VERBS: dict[str, tuple[str, Callable[[Any, argparse.Namespace], dict], Callable[[dict], None]]] = {
    "status": ("show the daemon's state", lambda c, a: c.status(), _print_status),
    "set": ("set a joint's setpoint: position [rad], velocity [rad/s], torque feed-forward [N m]",
            lambda c, a: c.set_setpoint(a.joint, a.position, a.velocity, a.torque_ff), lambda reply: None),
    "reset": ("re-enable the drives and clear a latched fault", lambda c, a: c.reset(), _print_reset),
    "stop": ("stop the daemon (drives are disabled)", lambda c, a: c.stop(), lambda reply: None),
}


def _cmd_daemon(args: argparse.Namespace) -> int:
    if getattr(args, "watch", False):  # status --watch: a live view (record.py)
        from . import record
        return record.run_watch(args)
    _, call, show = _DAEMON_VERBS[args.command]
    reply = _request(args, lambda c: call(c, args))
    if args.json:
        _print_json(reply)
    else:
        show(reply)
    return EXIT_OK


# --- vcan ---------------------------------------------------------------------------------

def _vcan(rest: list[str]) -> int:
    """`servoloop vcan [opts] -- CMD`: the harness gets rest untouched but for our own --version
    and --json; with --json its own failures (usage, timeout, harness) are one JSON error."""
    from . import vcan

    ours = rest[:rest.index("--")] if "--" in rest else rest
    if "--version" in ours:
        print(f"servoloop {version()}")
        return EXIT_OK
    as_json = "--json" in ours
    if as_json:
        rest = [a for i, a in enumerate(rest) if not (a == "--json" and i < len(ours))]
    try:
        code = vcan.main(rest, prog="servoloop vcan")
    except SystemExit as exc:  # argparse: --help (0) or a usage error (2), already on stderr
        code = exc.code if isinstance(exc.code, int) else EXIT_USAGE
        if code == EXIT_OK or not as_json:
            return code
        raise CliError("servoloop vcan: bad harness options (the message is on stderr)", code) from None
    if as_json and code in (vcan.EXIT_TIMEOUT, vcan.EXIT_HARNESS):
        what = "timed out" if code == vcan.EXIT_TIMEOUT else "failed (the message is on stderr)"
        raise CliError(f"servoloop vcan: the harness {what}", code)
    return code


# --- the parser ---------------------------------------------------------------------------

class _VersionAction(argparse.Action):
    """--version: looked up only when asked for (it loads the compiled core)."""

    def __init__(self, option_strings, dest, **kwargs):
        super().__init__(option_strings, dest, nargs=0, default=argparse.SUPPRESS,
                         help="print the version and exit")

    def __call__(self, parser, namespace, values, option_string=None):
        print(f"servoloop {version()}")
        parser.exit()


def _common() -> argparse.ArgumentParser:
    """--json and --version, for the top level and every verb. A new parser each time: parents
    share their actions, and the top level's set_defaults would otherwise reach the verbs'."""
    common = _Parser(add_help=False)
    common.add_argument("--json", action="store_true", default=argparse.SUPPRESS,
                        help="print the result, or the error, as one JSON document on stdout (docs/cli.md)")
    common.add_argument("--version", action=_VersionAction)
    return common


def build_parser() -> argparse.ArgumentParser:
    """The `servoloop` parser; every verb takes --json and --version (_common)."""
    common = _common()
    p = _Parser(prog="servoloop", description=__doc__, parents=[_common()],
                epilog="exit status: 0 ok, 1 refused or not settled, 2 usage or invalid config, "
                       "3 daemon unreachable (docs/cli.md)")
    p.set_defaults(json=False)
    sub = p.add_subparsers(dest="command", required=True, metavar="VERB")

    c = sub.add_parser("check", parents=[common], help="validate servoloopd config files",
                       description="Validate each config file (exit 2 if any is invalid); print warnings on stderr.")
    c.add_argument("config", nargs="+", help="TOML config file(s)")
    c.set_defaults(func=_cmd_check)

    d = sub.add_parser("demo", parents=[common], help="one simulated motor under closed-loop control over (virtual) CAN")
    d.add_argument("--out", default="servoloop-demo", help="folder for telemetry, plot and report")
    d.add_argument("--inside", action="store_true", help=argparse.SUPPRESS)  # already on vcan
    d.set_defaults(func=_cmd_demo)

    for name, (helptext, _, _) in _DAEMON_VERBS.items():
        s = sub.add_parser(name, parents=[common], help=helptext, description=helptext)
        if name == "set":
            s.add_argument("joint", help="joint name from the config")
            s.add_argument("position", type=float, help="position setpoint [rad]")
            s.add_argument("--velocity", type=float, default=0.0, help="velocity setpoint [rad/s] (default 0)")
            s.add_argument("--torque-ff", type=float, default=0.0, help="torque feed-forward [N m] (default 0)")
        s.add_argument("--socket", default=None,
                       help="control socket path (default $SERVOLOOP_RUNTIME_DIR/servoloopd.sock, "
                            "else /run/servoloop/servoloopd.sock)")
        s.set_defaults(func=_cmd_daemon)
        if name == "status":
            from . import record
            record.add_watch_arguments(s)

    from . import record
    record.add_record_parser(sub, parents=[common])

    # Parsed by the harness itself (main passes everything after `vcan` through); listed for --help.
    sub.add_parser("vcan", help="run a command where vcan interfaces exist (native or User-Mode Linux)",
                   add_help=False)
    return p


def _wants_json(argv: list[str]) -> bool:
    """--json among our own arguments (not CMD's after `vcan ... --`)."""
    return "--json" in (argv[:argv.index("--")] if "--" in argv else argv)


def main(argv: list[str] | None = None) -> int:
    """Run the CLI; returns the exit status (docs/cli.md)."""
    argv = sys.argv[1:] if argv is None else argv
    leading_json = list(itertools.takewhile(lambda a: a == "--json", argv))
    try:
        if argv[len(leading_json):len(leading_json) + 1] == ["vcan"]:
            # everything after `vcan` goes to the harness untouched (but for our --json)
            return _vcan(leading_json + argv[len(leading_json) + 1:])
        args = build_parser().parse_args(argv)
        return args.func(args)
    except CliError as exc:
        if _wants_json(argv):
            _print_json({"error": str(exc), "code": exc.code})
        else:
            print(f"{exc.usage}{exc}", file=sys.stderr)
        return exc.code


if __name__ == "__main__":
    sys.exit(main())
