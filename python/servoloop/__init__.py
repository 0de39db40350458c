"""servoloop: deterministic control of CAN-driven robot joints.

The compiled core lives in :mod:`servoloop._core`; this package adds the CLI (``servoloop``),
the daemon client, the demo and thin Python wrappers. Submodules: ``control`` (PID), ``lti``
(linear systems), ``vcan`` (the virtual-CAN harness), ``client`` (daemon socket client).
"""

from __future__ import annotations

__all__ = ["__version__", "load_config", "parse_config", "ConfigError", "Error"]

try:
    from ._core import ConfigError, Error, __version__, load_config, parse_config
except ImportError as exc:  # pragma: no cover - only when the extension was not built
    raise ImportError(
        "servoloop's compiled core (servoloop._core) is missing: install the package with "
        "`pip install .` from the repository (see README.md)"
    ) from exc
