"""The widget-free logic: command lines, output parsing, expressions, limits, processes."""

from __future__ import annotations

import doctest
import importlib.util
import os
import sys
import time

import pytest
from conftest import PLUGIN_ROOT, REPO
from rampgis_qgis.logic import commands, limits, parsing, process, selection, settings


@pytest.mark.parametrize("module", [commands, parsing, selection, limits])
def test_doctests(module):
    res = doctest.testmod(module, optionflags=doctest.NORMALIZE_WHITESPACE)
    assert res.failed == 0 and res.attempted > 0


def test_limits_json_is_generated_from_the_rule_files():
    spec = importlib.util.spec_from_file_location("gen_limits", PLUGIN_ROOT / "gen_limits.py")
    gen = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(gen)
    rules_dir = REPO / "rampgis" / "rules"
    if not rules_dir.is_dir():
        pytest.skip("no rampgis/rules beside the plugin")
    fresh = gen.render(gen.generate(rules_dir))
    shipped = (PLUGIN_ROOT / "rampgis_qgis" / "data" / "limits.json").read_text(encoding="utf-8")
    assert shipped == fresh, "stale limits.json: run python qgis_plugin/gen_limits.py"
    assert set(limits.limits()["rule_sets"]) == {"caltrans", "ada2010", "prowag2023"}


def test_aliases_put_the_limit_beside_each_value():
    assert limits.field_alias("A1") == "A1 running slope (%) ≤ 7.7"
    assert limits.field_alias("C3", "caltrans") == "C3 ramp width (in) ≥ 49.75"
    assert limits.field_alias("A1", "ada2010") == "A1 running slope (%) ≤ 8.33"
    assert limits.field_alias("A1", "/some/where/ada2010.toml").endswith("≤ 8.33")
    assert limits.field_alias("status") is None
    assert limits.feature_title("B") == "B cross slope (%) ≤ 1.7"


def test_assess_output_lines_are_read():
    lines = ["INFO rampgis.gis.write: created inventory /t/o.gpkg",
             "1 tile(s) done, 1 failed of 2; 2 ramp(s): 1 compliant, 1 review",
             "time 8.9s (435,021 points, 49,090 points/s); stages: read 0.3s",
             "failed bad.laz: bad.laz: the file ends early",
             "written to /t/o.gpkg",
             "\x1b[31merror: /t/x.laz: no such file\x1b[0m"]
    kinds = [parsing.classify(x).kind for x in lines]
    assert kinds == ["info", "summary", "info", "warning", "info", "error"]
    s = parsing.classify(lines[1]).summary
    assert (s.done, s.failed, s.total, s.ramps) == (1, 1, 2, 2)
    assert parsing.last_error(lines) == "/t/x.laz: no such file"
    assert parsing.classify("\rassess:  30%|###   | 3/10 [00:01<00:03]").progress == 30.0


def test_assess_command_line():
    cmd = commands.assess_command("/x/rampgis", ["t.laz"], "o.gpkg", rules="caltrans",
                                  labels_from_classification=True, workers=1)
    assert cmd[:3] == ["/x/rampgis", "-v", "assess"]
    assert cmd[-1] == "--no-progress" and "--labels-from-classification" in cmd
    assert cmd[cmd.index("-o") + 1] == "o.gpkg" and cmd[cmd.index("--workers") + 1] == "1"
    assert "--workers" not in commands.assess_command("r", ["t"], "o", workers=0)
    with pytest.raises(ValueError):
        commands.assess_command("r", [], "o")


@pytest.mark.parametrize(("status", "failed"), [
    ("non_compliant", "A,C"), ("non_compliant", "C"), ("review", ""), ("qc_failed", None),
    ("compliant", " A , K"), ("review", "AB"),
])
def test_expressions_equal_the_python_rules(qgis_app, status, failed):
    from qgis.core import QgsExpression, QgsExpressionContext, QgsFeature, QgsField, QgsFields
    from qgis.PyQt.QtCore import QVariant

    fields = QgsFields()
    fields.append(QgsField("status", QVariant.String))
    fields.append(QgsField("failed_features", QVariant.String))
    feat = QgsFeature(fields)
    feat.setAttributes([status, failed])
    ctx = QgsExpressionContext()
    ctx.setFeature(feat)
    for sts, feats, all_f in [(["non_compliant"], ["A"], False), (None, ["C", "K"], False),
                              (None, ["A", "C"], True), (["review", "qc_failed"], None, False),
                              (None, ["B"], False), (None, None, False)]:
        text = selection.attribute_expression(sts, feats, all_f)
        want = selection.matches(status, failed, statuses=sts, features=feats,
                                 all_features=all_f)
        if text is None:
            assert want
            continue
        expr = QgsExpression(text)
        assert not expr.hasParserError(), expr.parserErrorString()
        got = expr.evaluate(ctx)
        assert not expr.hasEvalError(), expr.evalErrorString()
        assert bool(got) == want, (text, status, failed)


def test_unknown_status_or_feature_is_refused():
    with pytest.raises(ValueError):
        selection.status_expression(["broken"])
    with pytest.raises(ValueError):
        selection.feature_expression(["Z"])


def test_executable_resolution(tmp_path):
    exe = tmp_path / "rampgis"
    exe.write_text("#!/bin/sh\n")
    exe.chmod(0o755)
    assert settings.resolve_executable(str(exe), env={}) == str(exe)
    assert settings.resolve_executable("", env={"RAMPGIS_EXE": str(exe)}) == str(exe)
    assert settings.resolve_executable("", env={}, which=lambda n: "/on/path/" + n) \
        == "/on/path/rampgis"
    with pytest.raises(settings.ExecutableNotFound):
        settings.resolve_executable("", env={}, which=lambda n: None)
    with pytest.raises(settings.ExecutableNotFound):
        settings.resolve_executable(str(tmp_path / "missing"), env={}, which=lambda n: None)


def test_the_setting_lives_under_rampgis(qgis_app, tmp_path):
    old = settings.configured_executable()
    try:
        settings.set_executable(tmp_path / "bin" / "rampgis")
        assert settings.configured_executable() == str(tmp_path / "bin" / "rampgis")
        from qgis.core import QgsSettings

        assert QgsSettings().value("rampgis/executable") == str(tmp_path / "bin" / "rampgis")
    finally:
        settings.set_executable(old or None)
    assert settings.configured_executable() == old


def test_run_command_streams_lines_and_exit_code():
    out, err = [], []
    res = process.run_command([sys.executable, "-c",
                               "import sys; print('a'); print('b', file=sys.stderr); "
                               "sys.exit(3)"], on_stdout=out.append, on_stderr=err.append)
    assert (res.returncode, out, err) == (3, ["a"], ["b"])


def test_run_command_cancel_kills_the_whole_process_group():
    code = ("import subprocess, sys, time\n"
            "subprocess.Popen([sys.executable, '-c', 'import time; time.sleep(60)'])\n"
            "print('started', flush=True)\n"
            "time.sleep(60)\n")
    seen = []
    pids = []
    t0 = time.monotonic()
    with pytest.raises(process.Canceled):
        process.run_command([sys.executable, "-c", code], on_stdout=seen.append,
                            on_start=pids.append, is_canceled=lambda: bool(seen))
    assert time.monotonic() - t0 < 10
    assert not process.process_group_alive(pids[0])
    with pytest.raises(ProcessLookupError):
        os.kill(pids[0], 0)


def test_run_command_missing_executable():
    with pytest.raises(FileNotFoundError):
        process.run_command(["/nonexistent/rampgis"])
