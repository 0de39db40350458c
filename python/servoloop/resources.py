"""The data files installed inside the package: the repository's share/ folder.

``share/dbc/odrive-cansimple-0.6.dbc`` (ODrive CANSimple 0.6), ``share/eds/servoloop-sim-cia402.eds``
(the simulated CiA 402 drive) and ``share/systemd/`` (servoloopd's unit and sysusers file), found
with :mod:`importlib.resources` wherever the package is installed. CMake users of the installed
C++ package get the same folder as ``servoloop_DATA_DIR`` (docs/cpp.md).
"""

from __future__ import annotations

from importlib import resources
from pathlib import Path


def data_dir() -> Path:
    """The installed share/ folder (dbc/, eds/, systemd/); a real directory, not a zip member."""
    return Path(str(resources.files("servoloop") / "share"))


def path(name: str) -> Path:
    """The installed data file `name`, relative to share/ (e.g. "dbc/odrive-cansimple-0.6.dbc");
    FileNotFoundError naming the folder and what it holds when there is no such file."""
    found = data_dir() / name
    if not found.is_file():
        held = sorted(str(p.relative_to(data_dir())) for p in data_dir().rglob("*") if p.is_file())
        raise FileNotFoundError(f"no data file {name!r} in {data_dir()} (there: {', '.join(held) or 'nothing'})")
    return found
