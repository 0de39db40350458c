"""One list of names for C++ and Python (tests/data/api_names.toml).

Every class, function, attribute and property that servoloop._core binds must be in the list with
the C++ name it stands for; every listed name must still be bound and its C++ name must exist in
the headers; where the Python name is not the C++ one the list says why. The Python wrappers
(servoloop.control, .lti, .dynamics, .trajectory) either re-export or wrap the bound name of
the same name, or list theirs in [python] with the reason it has no C++ twin.
"""

from __future__ import annotations

import functools
import importlib
import re
import tomllib
import types
from pathlib import Path

import pytest

from servoloop import _core

ROOT = Path(__file__).resolve().parents[2]
LIST = tomllib.loads((ROOT / "tests" / "data" / "api_names.toml").read_text())
SUBMODULES = ("lti", "trajectory", "dynamics")
WRAPPERS = ("control", "lti", "dynamics", "trajectory")
# pybind11 gives every enum type these two properties; they are not ours to name.
ENUM_PROPERTIES = {"name", "value"}


@functools.lru_cache(maxsize=None)
def bound_names() -> frozenset[str]:
    """Paths below servoloop._core of what it binds: module attributes and the public attributes
    each class defines itself (inherited ones are listed on the base)."""
    names = set()
    for prefix, module in [("", _core)] + [(f"{s}.", getattr(_core, s)) for s in SUBMODULES]:
        for name, value in vars(module).items():
            if name.startswith("_") or isinstance(value, types.ModuleType):
                continue
            names.add(prefix + name)
            if isinstance(value, type):
                own = set(vars(value)) - (ENUM_PROPERTIES if hasattr(value, "__members__") else set())
                names.update(f"{prefix}{name}.{attr}" for attr in own if not attr.startswith("_"))
    return frozenset(names)


def resolve(root: object, path: str) -> object:
    obj = root
    for part in path.split("."):
        obj = vars(obj)[part] if isinstance(obj, type) else getattr(obj, part)
    return obj


def entry(value) -> dict:
    return {"cpp": value} if isinstance(value, str) else value


def reason(value: str) -> str:
    return LIST["reasons"].get(value, value)


def code(path: Path) -> str:
    """A header without its comments (a name mentioned in a comment is not declared)."""
    return re.sub(r"//[^\n]*|/\*.*?\*/", "", path.read_text(), flags=re.S)


HEADERS = {p: code(p) for p in (ROOT / "cpp" / "include" / "servoloop").rglob("*.hpp")}
HEADERS.update({p: code(p) for p in (ROOT / "bindings").glob("*.hpp")})


DEFINITION = re.compile(r"\b(?:class|struct|enum class|enum)\s+(\w+)\b[^;{]*\{")
DEFINED: dict[str, list[Path]] = {}  # class, struct or enum name -> headers defining it
for _path, _text in HEADERS.items():
    for _name in set(DEFINITION.findall(_text)):
        DEFINED.setdefault(_name, []).append(_path)


def area_folder(parts: list[str]) -> Path:
    """Where servoloop::<area>::... is declared (servoloop::X: core; bindings: the bindings)."""
    area = parts[1] if len(parts) > 2 else "core"
    return ROOT / "bindings" if area == "bindings" else ROOT / "cpp" / "include" / "servoloop" / area


def cpp_name_exists(cpp: str) -> bool:
    """A class/struct/enum defined in its namespace's headers; `ns::Class::member` declared in
    the header defining Class; `ns::name` declared in the headers of the namespace."""
    parts = cpp.split("::")
    if parts[0] != "servoloop" or len(parts) < 2:
        return False
    folder = area_folder(parts)
    if any(p.is_relative_to(folder) for p in DEFINED.get(parts[-1], [])):
        return True
    owners = [p for p in DEFINED.get(parts[-2], []) if p.is_relative_to(folder)] if len(parts) > 2 else []
    files = owners or [p for p in HEADERS if p.is_relative_to(folder)]
    # Declared, not only mentioned: a function, a field, an enumerator or a constant.
    declared = re.compile(rf"\b{re.escape(parts[-1])}\s*(?:\(|;|=|\{{|,|\}})")
    return any(declared.search(HEADERS[p]) for p in files)


def same_name(python: str, cpp: str) -> bool:
    """The Python name is the C++ one; C++ enumerators kFooBar are foo_bar in Python."""
    last = cpp.split("::")[-1]
    if python == last:
        return True
    return last.startswith("k") and re.sub(r"(?<!^)(?=[A-Z])", "_", last[1:]).lower() == python


def test_every_bound_name_is_listed():
    missing = sorted(bound_names() - set(LIST["core"]))
    assert not missing, f"add these to tests/data/api_names.toml [core]: {missing}"


def test_every_listed_name_is_bound():
    stale = sorted(set(LIST["core"]) - bound_names())
    assert not stale, f"listed but no longer bound (remove or fix): {stale}"
    for path in LIST["core"]:
        resolve(_core, path)


def test_cpp_names_exist():
    unknown = []
    for path, value in LIST["core"].items():
        item = entry(value)
        if "deprecated" not in item and not cpp_name_exists(item["cpp"]):
            unknown.append(f"{path} = {item['cpp']}")
    assert not unknown, f"C++ names found in no header: {unknown}"


def test_differences_say_why():
    for path, value in LIST["core"].items():
        item = entry(value)
        if "deprecated" in item:
            continue
        python = path.split(".")[-1]
        if not same_name(python, item["cpp"]):
            assert reason(item.get("why", "")), f"{path} is {item['cpp']} in C++: say why in the list"


def test_deprecated_aliases_point_at_a_listed_name_and_warn():
    for path, value in LIST["core"].items():
        item = entry(value)
        if "deprecated" not in item:
            continue
        owner = path.rsplit(".", 1)[0]
        assert f"{owner}.{item['deprecated']}" in LIST["core"], path
        assert resolve(_core, path).__doc__ == f"Deprecated alias of {item['deprecated']}", path


def test_wrapper_names_are_bound_names_or_say_why_they_are_python_only():
    python_only = LIST["python"]
    for module_name in WRAPPERS:
        module = importlib.import_module(f"servoloop.{module_name}")
        core = _core if module_name == "control" else getattr(_core, module_name)
        for name in module.__all__:
            path = f"{module_name}.{name}"
            value = getattr(module, name)
            bound = vars(core).get(name)
            if bound is None and vars(_core).get(name) is not value:
                # Neither the bound name of that name nor a wrapper of it.
                assert reason(python_only.get(path, "")), f"servoloop.{path}: not bound, not in [python]"
            elif isinstance(value, type) and bound is not None and value is not bound:
                # A Python subclass of the bound class: what it adds is listed too.
                for attr in vars(value):
                    if not attr.startswith("_") and attr not in vars(bound):
                        assert reason(python_only.get(f"{path}.{attr}", "")), f"servoloop.{path}.{attr}"
    for path in python_only:
        module_name, rest = path.split(".", 1)
        resolve(importlib.import_module(f"servoloop.{module_name}"), rest)


@pytest.mark.parametrize("name", ["Error", "ConfigError", "CanError", "ProtocolError", "TimeoutError",
                                  "RealtimeError", "ArgumentError", "lti.DesignError"])
def test_every_exception_is_a_servoloop_error(name):
    assert issubclass(resolve(_core, name), _core.Error)


def test_every_bound_exception_is_listed_as_one():
    exceptions = [p for p in bound_names() if isinstance(resolve(_core, p), type)
                  and issubclass(resolve(_core, p), BaseException)]
    assert sorted(exceptions) == sorted(["Error", "ConfigError", "CanError", "ProtocolError",
                                         "TimeoutError", "RealtimeError", "ArgumentError",
                                         "lti.DesignError"])


# --- keyword names -----------------------------------------------------------------------

SIGNATURE = re.compile(r"^(?:\d+\. )?(\w+)\((.*)\)(?: -> .*)?$")


def overloads(obj) -> list[tuple[list[str], str]]:
    """(parameter names, docstring) of each overload of a pybind11 callable, from its signature
    lines ("name(a: T, b: U = ...) -> R" followed by the overload's own doc)."""
    doc = getattr(obj, "__doc__", None) or ""
    found: list[tuple[list[str], list[str]]] = []
    for line in doc.splitlines():
        m = SIGNATURE.match(line.strip())
        if m and m.group(1) == getattr(obj, "__name__", m.group(1)):
            # parameter names: identifiers before ':' at nesting depth 0
            depth, names, token = 0, [], ""
            for ch in m.group(2) + ",":
                if ch in "[(":
                    depth += 1
                elif ch in "])":
                    depth -= 1
                if depth == 0 and ch == ",":
                    name = token.strip().split(":")[0].split("=")[0].strip()
                    if name and name not in ("self", "*", "*args", "**kwargs"):
                        names.append(name)
                    token = ""
                else:
                    token += ch
            found.append((names, []))
        elif found:
            found[-1][1].append(line)
    return [(names, "\n".join(text)) for names, text in found]


def bound_callables():
    """(path, callable) of every bound function, method and constructor."""
    for path in sorted(bound_names()):
        owner, _, name = path.rpartition(".")
        obj = getattr(resolve(_core, owner) if owner else _core, name)  # getattr: staticmethods unwrapped
        if isinstance(obj, type):
            yield f"{path}.__init__", obj.__init__
        elif callable(obj):
            yield path, obj


def test_sample_periods_are_spelled_as_in_cpp():
    """C++ spells a sample period dt_s, but in lti (dt, python-control's and the C++ lti name);
    a bound `dt` elsewhere is only the deprecated overload kept for the old spelling."""
    wrong = []
    checked = 0
    for path, obj in bound_callables():
        for names, doc in overloads(obj):
            checked += 1
            if "dt" in names and not path.startswith("lti.") and "Deprecated" not in doc:
                wrong.append(f"{path}({', '.join(names)})")
    assert checked > 100  # the signatures were parsed
    assert not wrong, f"dt where C++ says dt_s: {wrong}"


@pytest.mark.parametrize("call, old", [
    (lambda t: t.RateLimiter(1.0, 2.0, dt=0.01), "dt"),
    (lambda t: t.JerkLimitedFilter(t.MotionLimits(1.0, 2.0, 10.0), dt=0.01), "dt"),
    (lambda t: t.FirstOrderLowPass.from_cutoff(5.0, dt=0.01), "dt"),
    (lambda t: t.FirstOrderLowPass.from_time_constant(tau=0.1, dt=0.01), "tau"),
    (lambda t: t.Biquad.butterworth_low_pass(5.0, dt=0.01), "dt"),
    (lambda t: t.Biquad.notch(5.0, 2.0, dt=0.01), "dt"),
])
def test_old_keyword_spellings_work_and_warn(call, old):
    from servoloop import trajectory as t

    with pytest.warns(DeprecationWarning, match=f"{old}=.*deprecated"):
        made = call(t)
    assert getattr(made, "dt_s", 0.01) == pytest.approx(0.01)


def test_the_package_exports_the_whole_exception_tree():
    import servoloop
    from servoloop import client

    for name in ("Error", "ConfigError", "CanError", "ProtocolError", "TimeoutError", "RealtimeError",
                 "ArgumentError"):
        assert getattr(servoloop, name) is getattr(_core, name), name
    assert "TimeoutError" not in servoloop.__all__  # a star import keeps the builtin
    assert servoloop.TimeoutError is not TimeoutError and issubclass(servoloop.TimeoutError, servoloop.Error)
    for exc in (client.DaemonError, client.DaemonConnectionError, client.DaemonTimeoutError):
        assert issubclass(exc, servoloop.Error), exc
