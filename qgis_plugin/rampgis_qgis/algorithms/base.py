"""What the algorithms that run the ``rampgis`` executable share."""

from __future__ import annotations

from collections.abc import Callable, Sequence

from qgis.core import QgsProcessingAlgorithm, QgsProcessingException, QgsProcessingFeedback

from ..log import get_logger
from ..logic.parsing import Line, classify, last_error
from ..logic.process import Canceled, CommandResult, run_command
from ..logic.settings import ExecutableNotFound, executable

__all__ = ["RampgisAlgorithm", "run_rampgis", "rampgis_executable"]

log = get_logger("rampgis_qgis.algorithms")


def rampgis_executable() -> str:
    """The configured executable, as a Processing error when there is none."""
    try:
        return executable()
    except ExecutableNotFound as exc:
        raise QgsProcessingException(str(exc)) from None


def _report(feedback: QgsProcessingFeedback, line: Line, stream: str) -> None:
    if not line.text:
        return
    if line.kind == "error":
        feedback.reportError(line.text, False)
    elif line.kind == "warning":
        feedback.pushWarning(line.text) if hasattr(feedback, "pushWarning") else \
            feedback.reportError(line.text, False)
    elif line.kind == "progress":
        pass
    elif stream == "stderr":
        feedback.pushConsoleInfo(line.text)
    else:
        feedback.pushInfo(line.text)
    if line.progress is not None:
        feedback.setProgress(line.progress)


def run_rampgis(cmd: Sequence[str], feedback: QgsProcessingFeedback, *,
                on_line: Callable[[Line], None] | None = None,
                ok_codes: Sequence[int] = (0,)) -> CommandResult | None:
    """Run *cmd*, forwarding its lines to *feedback*; ``None`` when the user cancelled.

    Every stdout and stderr line goes to the feedback (errors and warnings as such,
    progress bars as the progress); *on_line* sees each parsed line.

    Raises
    ------
    QgsProcessingException
        The executable cannot be started, or it exits with a code not in *ok_codes*
        (the message is its last ``error:`` line).
    """
    feedback.pushCommandInfo(" ".join(_quote(c) for c in cmd))
    log.info("running %s", " ".join(cmd))

    def handler(stream: str):
        def f(raw: str) -> None:
            line = classify(raw)
            _report(feedback, line, stream)
            if on_line is not None:
                on_line(line)
        return f

    def started(pid: int) -> None:
        feedback.pushDebugInfo(f"started process {pid}")

    try:
        result = run_command(cmd, on_stdout=handler("stdout"), on_stderr=handler("stderr"),
                             is_canceled=feedback.isCanceled, on_start=started)
    except Canceled as exc:
        feedback.pushInfo(f"canceled: {exc}")
        log.info("canceled: %s", exc)
        return None
    except FileNotFoundError as exc:
        raise QgsProcessingException(f"cannot run {cmd[0]}: {exc}") from None
    except PermissionError as exc:
        raise QgsProcessingException(f"cannot run {cmd[0]}: {exc}") from None
    if result.returncode not in ok_codes:
        msg = last_error(result.stderr) or last_error(result.stdout) or "no message"
        raise QgsProcessingException(
            f"rampgis failed (exit code {result.returncode}): {msg}")
    return result


def _quote(arg: str) -> str:
    return f'"{arg}"' if (" " in arg or not arg) else arg


class RampgisAlgorithm(QgsProcessingAlgorithm):
    """Common names, group and help of the provider's algorithms."""

    _name = ""
    _display = ""
    _help = ""

    def name(self) -> str:  # noqa: D102
        return self._name

    def displayName(self) -> str:  # noqa: D102, N802
        return self._display

    def group(self) -> str:  # noqa: D102
        return ""

    def groupId(self) -> str:  # noqa: D102, N802
        return ""

    def shortHelpString(self) -> str:  # noqa: D102, N802
        return self._help

    def createInstance(self):  # noqa: D102, N802
        return type(self)()

    def enums_given(self, parameters, name: str, context) -> list[int]:
        """The indices chosen for an optional multiple enum; ``[]`` when none is given.

        (``parameterAsEnums`` answers ``[0]`` for an optional enum left empty.)
        """
        value = parameters.get(name)
        if value is None or (isinstance(value, (str, list, tuple)) and len(value) == 0):
            return []
        return list(self.parameterAsEnums(parameters, name, context))
