"""The entry point: library errors and usage errors end in exit code 2, never a traceback."""

from __future__ import annotations

import sys

import pytest

from rampgis.cli.main import main


@pytest.mark.parametrize(
    "argv, message",
    [
        (["synth", "out", "--no-such-option"], "No such option"),
        (["measure", "/no/such/ramp.las"], "no such file"),
    ],
)
def test_errors_exit_2_with_a_message(monkeypatch, capsys, argv, message):
    monkeypatch.setattr(sys, "argv", ["rampgis", *argv])
    with pytest.raises(SystemExit) as info:
        main()
    assert info.value.code == 2
    err = capsys.readouterr().err
    assert message in err
    assert "Traceback" not in err


def test_version_exits_0(monkeypatch, capsys):
    monkeypatch.setattr(sys, "argv", ["rampgis", "--version"])
    with pytest.raises(SystemExit) as info:
        main()
    assert info.value.code in (0, None)
    assert "rampgis" in capsys.readouterr().out
