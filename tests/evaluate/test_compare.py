"""``rampgis compare``: hand-computed agreement numbers, lower bounds, the CLI, bad input."""

from __future__ import annotations

import json
import logging
import math
from pathlib import Path

import pandas as pd
import pytest
import typer
from typer.testing import CliRunner

from rampgis.cli.compare import register
from rampgis.errors import InputDataError, RampgisError, RampgisIOError
from rampgis.evaluate.compare import (
    compare_records,
    format_summary,
    load_field_sheet,
    load_records,
    write_comparison,
)
from rampgis.evaluate.compare_inputs import match_records
from rampgis.evaluate.splits import default_real_dir

runner = CliRunner()

# Three records (r3 failed QC) and a fourth without a field row. By hand, caltrans:
#   A (<= 7.7):  r1 auto 7.9 fail / field 7.6 pass -> conflict, both in the 5 % band
#                [7.315, 8.085];  det-2 auto 6.2 pass / field 8.5 fail -> unsafe, outside
#                the 10 % band [6.93, 8.47].
#   B (<= 1.7):  r1 1.0 / 1.2 agree;  det-2 B1 null -> not compared.
#   C (>= 49.75): r1 C1 46 fail / 50 pass (C2 blank in the field: left out) -> conflict
#                outside the 5 % band [47.26, 52.24], inside the 10 % band [44.78, 54.73];
#                det-2 50.5 / 50.0 agree.
#   L (>= 49.75): r1 L1 null with lower bound 80 -> min(80, 60) = 60 / min(85, 62) agree;
#                det-2 L1 bound 40 does not clear the limit -> only L2 55 / 54, agree.
#   M (>= 47.75): r1 48 pass / 47.5 fail -> unsafe, inside the 5 % band;  det-2 agree.
#   compared 9 of 15 (r3: 5 qc_failed, det-2 B), conflicts 4 / 2 / 1 at 0 / 5 / 10 %.
RECORDS = {
    "r1.json": {"ramp_id": "r1", "status": "review", "source": "/scan/r1.las",
                "measurements": {"A1": 7.5, "A2": 7.9, "A3": 7.0, "B1": 1.0, "C1": 46.0,
                                 "C2": 50.0, "L1": None, "L2": 60.0, "M1": 48.0},
                "lower_bounds": {"L1": 80.0}},
    "det2.json": {"ramp_id": "det-2", "status": "compliant", "source": "C:\\scans\\r2.las",
                  "measurements": {"A1": 6.0, "A2": 6.2, "A3": 6.1, "B1": None, "C1": 50.5,
                                   "C2": 51.0, "L1": None, "L2": 55.0, "M1": 48.0},
                  "lower_bounds": {"L1": 40.0}},
    "r3.json": {"ramp_id": "r3", "status": "qc_failed", "qc": {"passed": False},
                "measurements": {"A1": None, "A2": None}},
    "r4.json": {"ramp_id": "r4", "status": "compliant", "measurements": {"A1": 5.0}},
}
FIELD = (
    "File Name,A1,A2,A3,B1,C1,C2,L1,L2,M1,Inspector\n"
    "r1.las,7.4,7.6,7.2,1.2,50,,85,62,47.5,JD\n"
    "r2.las,8.5,6.5,6.4,1.0,50.25,50,45,54,48.5,JD\n"
    "r3.las,7.0,7.0,7.0,1.0,50,50,60,60,48,JD\n"
)


@pytest.fixture
def app(cli_app) -> typer.Typer:
    return cli_app(register)


@pytest.fixture
def case(tmp_path) -> tuple[Path, Path]:
    rec_dir = tmp_path / "records"
    rec_dir.mkdir()
    for name, rec in RECORDS.items():
        (rec_dir / name).write_text(json.dumps(rec))
    (rec_dir / "ramps.json").write_text(json.dumps({"scene": 1}))  # not a record: skipped
    field = tmp_path / "field.csv"
    field.write_text(FIELD)
    return rec_dir, field


def _one_line_error(res) -> str:
    assert res.exit_code == 2, res.output
    assert "Traceback" not in res.output
    errors = [ln for ln in res.output.splitlines() if ln.startswith("error:")]
    assert len(errors) == 1, res.output
    return errors[0]


def test_hand_computed_numbers(case):
    rec_dir, field_csv = case
    records = load_records(rec_dir)
    assert sorted(records) == ["det-2", "r1", "r3", "r4"]
    field = load_field_sheet(field_csv)
    assert field.index.name == "File Name" and list(field.columns)[-1] == "M1"
    assert math.isnan(field.at["r1.las", "C2"])
    cmp = compare_records(records, field, rules="caltrans", margins=(0, 5, 10))
    assert cmp.matches == {"r1.las": "r1", "r2.las": "det-2", "r3.las": "r3"}
    assert cmp.warnings == ["1 record(s) have no field row: r4"]

    subs = cmp.subfeatures.set_index("sub_feature")
    assert subs.loc["A1", ["n", "mean_diff", "mean_abs_diff", "min_diff", "max_diff"]].tolist() \
        == pytest.approx([2, -1.2, 1.3, -2.5, 0.1])
    assert subs.loc["A2", ["mean_diff", "mean_abs_diff"]].tolist() == pytest.approx([0.0, 0.3])
    assert subs.loc["C1", ["n", "mean_diff", "mean_abs_diff"]].tolist() == \
        pytest.approx([2, -1.875, 2.125])
    assert subs.loc["C2", "n"] == 1 and subs.loc["B1", "n"] == 1
    assert subs.loc["L1", "n"] == 0  # the lower bound never enters the differences
    assert subs.loc["L2", ["mean_diff", "mean_abs_diff"]].tolist() == pytest.approx([-0.5, 1.5])
    assert subs.loc["A1", "unit"] == "pct" and subs.loc["M1", "unit"] == "in"

    feats = cmp.features.set_index("feature")
    assert list(feats.index) == ["A", "B", "C", "L", "M"]
    cols = ["n_compared", "n_not_compared", "conflicts", "unsafe", "conflicts_5", "conflicts_10"]
    assert feats.loc["A", cols].tolist() == [2, 1, 2, 1, 1, 1]
    assert feats.loc["B", cols].tolist() == [1, 2, 0, 0, 0, 0]
    assert feats.loc["C", cols].tolist() == [2, 1, 1, 0, 1, 0]
    assert feats.loc["L", cols].tolist() == [2, 1, 0, 0, 0, 0]
    assert feats.loc["M", cols].tolist() == [2, 1, 1, 1, 0, 0]
    assert feats.loc["B", ["n_qc_failed", "n_no_auto"]].tolist() == [1, 1]
    assert feats.loc["A", ["agreement_0", "agreement_5"]].tolist() == [0.0, 0.5]
    assert feats.loc["A", "mean_diff"] == pytest.approx(-2.9 / 6)

    s = cmp.summary
    assert s["n_ramps_matched"] == 3 and s["n_qc_failed"] == 1 and s["n_subfeatures"] == 8
    assert s["n_compared"] == 9 and s["n_assessments"] == 15 and s["coverage"] == 0.6
    assert s["conflicts"] == {"0": 4, "5": 2, "10": 1}
    assert s["agreement"] == pytest.approx({"0": 5 / 9, "5": 7 / 9, "10": 8 / 9})
    assert s["unsafe"] == 2 and s["unsafe_rate"] == pytest.approx(2 / 9)
    assert s["slope_mean_abs_diff_pct"] == pytest.approx(3.9 / 7)
    assert s["length_mean_abs_diff_in"] == pytest.approx(9.25 / 7)
    assert s["groups"]["width_CK"]["mean_abs_diff_in"] == pytest.approx(1.75)
    assert s["groups"]["width_CK"]["mean_diff_in"] == pytest.approx(-2.75 / 3)
    assert s["groups"]["landing_depth_L"]["mean_abs_diff_in"] == pytest.approx(1.5)
    assert s["unmatched_records"] == ["r4"] and s["unmatched_field_rows"] == []
    assert format_summary(cmp).startswith(
        "3 ramps (1 qc_failed), 8 sub-features: slopes mean |d| 0.56 pp, lengths mean |d| "
        "1.3 in; agreement 0.56 (0 %) 0.78 (5 %) 0.89 (10 %); unsafe 2/9 (by verdict 1/4; "
        "ramps the sheet fails called compliant 1/2)")
    # r1 is review without its review list: its features' verdicts are unknown
    assert s["n_verdict_known"] == 4 and s["ramps_called_compliant_field_fails"] == ["det-2"]

    pairs = cmp.pairs.set_index(["ramp_id", "sub_feature"])
    assert len(cmp.pairs) == 3 * 9
    assert pairs.loc[("r1", "L1"), "lower_bound"] == 80.0
    assert not pairs.loc[("r1", "L1"), "compared"] and math.isnan(pairs.loc[("r1", "L1"), "diff"])
    assert not pairs.loc[("r3", "A1"), "compared"]


def test_lower_bounds():
    field = pd.DataFrame({"L1": [45.0, 60.0, 60.0], "L2": [60.0, 60.0, 60.0],
                          "A1": [8.0, 8.0, 8.0]},
                         index=pd.Index(["a", "b", "c"], name="ramp_id"))
    recs = {
        # L1 null, bound 80 clears 49.75: counts as 80 (a pass) -> field L1 45 fails: unsafe
        "a": {"ramp_id": "a", "measurements": {"L1": None, "L2": None, "A1": None},
              "lower_bounds": {"L1": 80.0, "A1": 3.0}},
        # bound 40 does not clear the limit: L not compared
        "b": {"ramp_id": "b", "measurements": {"L1": None}, "lower_bounds": {"L1": 40.0}},
        # no bound at all
        "c": {"ramp_id": "c", "measurements": {"L1": None}},
    }
    cmp = compare_records(recs, field)
    a = cmp.assessments.set_index(["ramp_id", "feature"])
    row = a.loc[("a", "L")]
    assert row.compared and row.auto_from_bound and row.n_sub == 1
    assert row.auto_worst == 80.0 and row.field_worst == 45.0
    assert row.auto_pass and not row.field_pass and row.unsafe
    assert a.loc[("b", "L"), "reason"] == "no auto value"
    assert a.loc[("c", "L"), "reason"] == "no auto value"
    assert a.loc[("a", "A"), "reason"] == "no auto value"  # bounds never help a max feature
    assert cmp.subfeatures.set_index("sub_feature").loc["L1", "n"] == 0
    assert cmp.summary["n_compared"] == 1 and cmp.summary["unsafe"] == 1


def test_unsafe_by_the_records_own_verdict():
    # limits (caltrans): A <= 7.7 %, C >= 49.75 in; the sheet fails A on every ramp
    field = pd.DataFrame({"A1": [8.4, 8.4, 8.4, 8.4, 7.0], "C1": [48.0, 48.0, 48.0, 48.0, 50.0]},
                         index=pd.Index(["v", "w", "x", "y", "z"], name="ramp_id"))
    m = {"A1": 7.5, "C1": 50.5}  # both pass by value on every ramp
    recs = {
        # the verdict says review for both: neither is what a user would certify
        "v": {"ramp_id": "v", "status": "review", "measurements": m,
              "failed_features": [], "review_features": ["A", "C"]},
        # review for C only: A passes by the verdict -> unsafe by verdict
        "w": {"ramp_id": "w", "status": "review", "measurements": m,
              "failed_features": [], "review_features": ["C"]},
        # compliant: every feature passes by the verdict; a ramp called compliant
        "x": {"ramp_id": "x", "status": "compliant", "measurements": m,
              "failed_features": [], "review_features": []},
        # a GeoPackage-like row: failed_features as a string, review not stated
        "y": {"ramp_id": "y", "status": "non_compliant", "measurements": m,
              "failed_features": "C"},
        # the sheet passes z: nothing unsafe there whatever the verdict
        "z": {"ramp_id": "z", "status": "compliant", "measurements": m,
              "failed_features": [], "review_features": []},
    }
    cmp = compare_records(recs, field)
    a = cmp.assessments.set_index(["ramp_id", "feature"])
    assert a.auto_verdict.to_dict() == {
        ("v", "A"): "review", ("v", "C"): "review", ("w", "A"): "pass", ("w", "C"): "review",
        ("x", "A"): "pass", ("x", "C"): "pass", ("y", "A"): "", ("y", "C"): "fail",
        ("z", "A"): "pass", ("z", "C"): "pass"}
    assert a.unsafe.sum() == 8  # by value: A and C on v, w, x, y
    assert sorted(a.index[a.unsafe_verdict.astype(bool)]) == [("w", "A"), ("x", "A"),
                                                              ("x", "C")]
    s = cmp.summary
    assert s["unsafe"] == 8 and s["n_compared"] == 10
    assert s["unsafe_verdict"] == 3 and s["n_verdict_known"] == 9
    assert s["unsafe_verdict_rate"] == pytest.approx(3 / 9)
    assert s["n_ramps_field_fails"] == 4 and s["ramps_called_compliant_field_fails"] == ["x"]
    feats = cmp.features.set_index("feature")
    assert feats.loc["A", "unsafe_verdict"] == 2 and feats.loc["C", "unsafe_verdict"] == 1
    assert "(by verdict 3/9; ramps the sheet fails called compliant 1/4)" in format_summary(cmp)
    with pytest.raises(InputDataError, match="failed_features"):
        compare_records({"v": {**recs["v"], "failed_features": [3]}}, field.loc[["v"]])


def test_field_sheet_cells_and_keys(tmp_path):
    p = tmp_path / "sheet.csv"
    p.write_text('\ufeffRamp ID,File Name,a1,C1,Notes\n'
                 ' x1 ,x1.las,7.1 %,"49 3/4""",hi\n'
                 'x2,x2.las,NA,3/4,\n'
                 ',,,,\n', encoding="utf-8")
    field = load_field_sheet(p)
    assert field.index.name == "Ramp ID" and list(field.index) == ["x1", "x2"]
    assert field.loc["x1"].tolist() == [7.1, 49.75]
    assert math.isnan(field.at["x2", "A1"]) and field.at["x2", "C1"] == 0.75
    semi = tmp_path / "semi.csv"
    semi.write_text("File Name;A1\nr.las;6.5\n")
    assert load_field_sheet(semi).at["r.las", "A1"] == 6.5


def test_matching_prefers_ramp_id_and_refuses_ambiguity():
    recs = {"r1": {"source": "/a/other.las"}, "x": {"source": "/a/r1.las"}}
    assert match_records(recs, ["r1.las"]) == {"r1.las": "r1"}
    assert match_records(recs, ["r1"]) == {"r1": "r1"}
    with pytest.raises(InputDataError, match="several records"):
        match_records({"a": {"source": "/t/tile.laz"}, "b": {"source": "/t/tile.laz"}},
                      ["tile.laz"])


def test_geopackage_records(tmp_path, case):
    gpd = pytest.importorskip("geopandas")
    from shapely.geometry import Point

    rows = [{"ramp_id": "r1", "source": "r1.las", "status": "review", "A1": 7.5, "A2": 7.9,
             "A3": None, "geometry": Point(0, 0)},
            {"ramp_id": "r2", "source": "r2.las", "status": "qc_failed", "A1": None, "A2": None,
             "A3": None, "geometry": Point(1, 1)}]
    path = tmp_path / "run.gpkg"
    gpd.GeoDataFrame(rows, crs="EPSG:2226").to_file(path, layer="ramps", driver="GPKG")
    records = load_records(path)
    assert records["r1"]["measurements"]["A2"] == 7.9
    assert records["r1"]["measurements"]["A3"] is None
    assert records["r2"]["status"] == "qc_failed"
    cmp = compare_records(records, load_field_sheet(case[1]), allow_missing=True)
    assert cmp.matches == {"r1.las": "r1", "r2.las": "r2"}
    assert cmp.warnings == ["1 field row(s) have no record: r3.las"]


def test_cli_writes_all_files_and_prints_summary(app, case, tmp_path):
    rec_dir, field_csv = case
    out = tmp_path / "out"
    res = runner.invoke(app, ["compare", str(rec_dir / "r1.json"), str(rec_dir / "det2.json"),
                              str(rec_dir / "r3.json"), str(rec_dir / "r4.json"),
                              str(field_csv), "-o", str(out), "--margins", "0,5,10"])
    assert res.exit_code == 0, res.output
    assert "3 ramps (1 qc_failed), 8 sub-features" in res.stdout
    assert "agreement 0.56 (0 %) 0.78 (5 %) 0.89 (10 %); unsafe 2/9" in res.stdout
    assert "agree@5%" in res.stdout  # the per-feature table
    assert "warning: 1 record(s) have no field row: r4" in res.output
    for name in ("subfeatures.csv", "features.csv", "pairs.csv", "assessments.csv",
                 "summary.json", "differences.png", "conflicts.png", "agreement.png"):
        assert (out / name).stat().st_size > 0, name
    assert (out / "agreement.png").read_bytes()[:4] == b"\x89PNG"
    summary = json.loads((out / "summary.json").read_text())
    assert summary["unsafe"] == 2 and summary["conflicts"]["5"] == 2
    feats = pd.read_csv(out / "features.csv")
    assert feats.conflicts.tolist() == [2, 0, 1, 0, 1]
    assert len(pd.read_csv(out / "pairs.csv")) == 27


def _bad(tmp_path, name: str, text: str) -> str:
    p = tmp_path / name
    p.write_text(text)
    return str(p)


@pytest.mark.parametrize("kind, words", [
    ("missing_csv", ["nope.csv", "no such field sheet"]),
    ("no_value_columns", ["no A1 ... N2 column", "Inspector"]),
    ("no_key_column", ["no 'File Name' or 'ramp_id' column"]),
    ("non_numeric", ["row 'r2.las'", "column C1", "'about 50'", "not a number"]),
    ("bad_json", ["broken.json", "not valid JSON"]),
    ("not_a_record", ["other.json", "not a rampgis record"]),
    ("no_match", ["no record matches any field row", "zz.las"]),
    ("missing_record", ["1 field row(s) have no record: r3.las", "--allow-missing"]),
    ("bad_margins", ["margins", "0,5,10"]),
])
def test_bad_input_exit_2(app, case, tmp_path, kind, words):
    rec_dir, field_csv = case
    recs = [str(rec_dir / n) for n in ("r1.json", "det2.json", "r3.json")]
    field, extra = str(field_csv), []
    if kind == "missing_csv":
        field = str(tmp_path / "nope.csv")
    elif kind == "no_value_columns":
        field = _bad(tmp_path, "f.csv", "File Name,Inspector\nr1.las,JD\n")
    elif kind == "no_key_column":
        field = _bad(tmp_path, "f.csv", "Name,A1\nr1.las,7\n")
    elif kind == "non_numeric":
        field = _bad(tmp_path, "f.csv", FIELD.replace("50.25", "about 50"))
    elif kind == "bad_json":
        recs.append(_bad(tmp_path, "broken.json", '{"ramp_id": "x", '))
    elif kind == "not_a_record":
        recs.append(_bad(tmp_path, "other.json", '{"scene": 3}'))
    elif kind == "no_match":
        field = _bad(tmp_path, "f.csv", "File Name,A1\nzz.las,7\n")
    elif kind == "missing_record":
        recs = recs[:2]
    elif kind == "bad_margins":
        extra = ["--margins", "five"]
    res = runner.invoke(app, ["compare", *recs, field, "-o", str(tmp_path / "o"), *extra])
    line = _one_line_error(res)
    for w in words:
        assert w in line, line


def test_allow_missing_and_library_errors(app, case, tmp_path):
    rec_dir, field_csv = case
    res = runner.invoke(app, ["compare", str(rec_dir / "r1.json"), str(field_csv),
                              "-o", str(tmp_path / "o"), "--allow-missing"])
    assert res.exit_code == 0, res.output
    assert "warning: 2 field row(s) have no record: r2.las, r3.las" in res.output
    assert res.stdout.strip().splitlines()[-1].startswith("1 ramps, ")
    with pytest.raises(RampgisIOError):
        load_records(tmp_path / "none")
    with pytest.raises(InputDataError, match="appears twice"):
        load_records([rec_dir / "r1.json", rec_dir / "r1.json"])
    with pytest.raises(InputDataError, match="A2: 'x' is not a number"):
        load_records(_bad(tmp_path, "v.json", '{"ramp_id": "v", "measurements": {"A2": "x"}}'))
    with pytest.raises(RampgisError, match="cannot write"):
        blocker = tmp_path / "file"
        blocker.write_text("")
        cmp = compare_records(load_records(rec_dir), load_field_sheet(field_csv))
        write_comparison(cmp, blocker / "sub", plots=False)


def test_registered_in_the_main_app():
    from rampgis.cli.main import SUBCOMMAND_MODULES, app

    assert "rampgis.cli.compare" in SUBCOMMAND_MODULES
    try:
        res = runner.invoke(app, ["compare", "--help"])
    finally:  # drop the stderr log handler the root callback installs
        logger = logging.getLogger("rampgis")
        for h in [h for h in logger.handlers if getattr(h, "_rampgis_cli", False)]:
            logger.removeHandler(h)
    assert res.exit_code == 0 and "FIELD.csv" in res.output and "--allow-missing" in res.output


def _real_measured_dir() -> Path | None:
    candidates = [default_real_dir().parent / "real_measured",
                  Path(__file__).resolve().parents[2].parent / "shared" / "data" / "real_measured"]
    return next((c for c in candidates if (c / "manual_measurements.csv").is_file()), None)


@pytest.mark.real
def test_real_field_sheet_reads():
    folder = _real_measured_dir()
    if folder is None:
        pytest.skip("real_measured/manual_measurements.csv not found")
    field = load_field_sheet(folder / "manual_measurements.csv")
    assert field.shape == (5, 35)
    assert field.index.name == "File Name"
    assert field.notna().all().all()
