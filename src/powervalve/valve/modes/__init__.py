"""The valve's modes, one file each (:class:`~powervalve.valve.modes.base.ValveMode`).

Every module of this package is imported here, and each mode registers itself by being
defined: a new mode is one new file (and its test).
"""

from __future__ import annotations

import importlib
import pkgutil

from .base import ValveMode, ValveSettings, honouring, mode_class, registered

for _info in pkgutil.iter_modules(__path__):
    if _info.name != "base":
        importlib.import_module(f"{__name__}.{_info.name}")

#: The registered modes, the default first.
MODES: tuple[str, ...] = registered()

__all__ = ["MODES", "ValveMode", "ValveSettings", "honouring", "mode_class", "registered"]
