"""The plugin's settings, all in one place: ``QgsSettings`` keys under ``rampgis/``.

The only setting is the path of the ``rampgis`` executable. Where it is unset the
environment variable ``RAMPGIS_EXE`` is used, then ``rampgis`` found on ``PATH``.
"""

from __future__ import annotations

import os
import shutil
from pathlib import Path

__all__ = ["SETTINGS_PREFIX", "EXECUTABLE_KEY", "ENV_EXECUTABLE", "ExecutableNotFound",
           "configured_executable", "set_executable", "executable"]

#: Group of every key of the plugin in ``QgsSettings``.
SETTINGS_PREFIX = "rampgis/"
#: Key of the executable path.
EXECUTABLE_KEY = SETTINGS_PREFIX + "executable"
#: Environment variable consulted when the setting is empty.
ENV_EXECUTABLE = "RAMPGIS_EXE"


class ExecutableNotFound(RuntimeError):
    """No usable ``rampgis`` executable: neither set, nor in the environment, nor on PATH."""


def _settings():
    from qgis.core import QgsSettings

    return QgsSettings()


def configured_executable() -> str:
    """The executable path stored in the settings (``""`` when unset)."""
    value = _settings().value(EXECUTABLE_KEY, "", type=str)
    return str(value or "").strip()


def set_executable(path: str | os.PathLike | None) -> None:
    """Store (or, with ``None`` / ``""``, clear) the executable path."""
    s = _settings()
    if path is None or not str(path).strip():
        s.remove(EXECUTABLE_KEY)
    else:
        s.setValue(EXECUTABLE_KEY, str(path).strip())


def resolve_executable(configured: str, env: dict[str, str] | None = None,
                       which=shutil.which) -> str:
    """The executable to run: *configured*, else ``$RAMPGIS_EXE``, else ``rampgis`` on PATH.

    Raises
    ------
    ExecutableNotFound
        When the chosen path is not an executable file, or nothing is found.
    """
    env = os.environ if env is None else env
    for origin, candidate in (("the plugin setting " + EXECUTABLE_KEY, configured),
                              ("$" + ENV_EXECUTABLE, env.get(ENV_EXECUTABLE, ""))):
        candidate = (candidate or "").strip()
        if not candidate:
            continue
        p = Path(candidate).expanduser()
        if p.is_file() and os.access(p, os.X_OK):
            return str(p)
        found = which(candidate)
        if found:
            return found
        raise ExecutableNotFound(f"{origin} names {candidate!r}, which is not an executable "
                                 "file; fix it under Plugins > rampgis > Set the rampgis "
                                 "executable")
    found = which("rampgis")
    if found:
        return found
    raise ExecutableNotFound("the rampgis executable was not found on PATH; install rampgis "
                             "(pip install rampgis) or set its path under Plugins > rampgis > "
                             "Set the rampgis executable")


def executable() -> str:
    """:func:`resolve_executable` of the stored setting."""
    return resolve_executable(configured_executable())
