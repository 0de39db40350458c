"""servoloop: deterministic control of CAN-driven robot joints.

The compiled core lives in :mod:`servoloop._core`; this package adds the CLI (``servoloop``),
the daemon client, the demo and thin Python wrappers. Submodules: ``control`` (PID), ``lti``
(linear systems), ``trajectory``, ``vcan`` (the virtual-CAN harness), ``client`` (daemon socket
client), ``resources`` (the installed DBC, EDS and systemd files). The pure-Python parts
(client, vcan, resources) import without the compiled core.
"""

from __future__ import annotations

__all__ = ["__version__", "load_config", "parse_config", "Error", "ConfigError", "CanError",
           "ProtocolError", "RealtimeError", "ArgumentError"]

# The whole exception tree (docs/python_api.md); servoloop.TimeoutError is left out of __all__ so
# that `from servoloop import *` does not shadow the builtin TimeoutError.
_CORE_NAMES = set(__all__) | {"TimeoutError"}


def __getattr__(name: str):
    if name not in _CORE_NAMES:
        raise AttributeError(f"module 'servoloop' has no attribute {name!r}")
    try:
        from . import _core
    except ImportError as exc:  # only when the extension was not built
        raise ImportError(
            "servoloop's compiled core (servoloop._core) is missing: install the package with "
            "`pip install .` from the repository (see README.md)"
        ) from exc
    return getattr(_core, name)
