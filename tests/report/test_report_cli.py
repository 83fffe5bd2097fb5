"""``rampgis report``: pages, their text against the GeoPackage, and the errors."""

from __future__ import annotations

import csv
import re

import pypdf
import pytest

from rampgis.gis.metadata import read_run_meta, write_run_meta
from rampgis.gis.read import read_ramps
from rampgis.rules import FEATURES, SUBFEATURES, load_rules

#: Feature names as the page writes them (the test's own copy: a renamed feature fails).
NAMES = {
    "A": "running slope", "B": "cross slope", "C": "ramp width", "D": "left flare slope",
    "E": "right flare slope", "F": "gutter slope", "G": "gutter counter slope",
    "H": "road cross slope", "I": "landing cross slope", "J": "landing slope",
    "K": "landing width", "L": "landing depth", "M": "warning surface width",
    "N": "warning surface depth",
}
SLOPES = set("ABDEFGHIJ")


def _num(v: float) -> str:
    s = f"{v:.2f}"
    return s.lstrip("-") if float(s) == 0 else s


def _value(key: str, v) -> str:
    if v is None or v != v:
        return "—"
    return f"{_num(v)} {'%' if key[0] in SLOPES else 'in'}"


def _limit(letter: str, rules) -> str:
    rule = rules.features.get(letter)
    if rule is None:
        return "not regulated"
    return f"{'≤' if rule.max is not None else '≥'} {rule.limit:g} " \
           f"{'%' if letter in SLOPES else 'in'}"


def _result(letter: str, flag, rules) -> str:
    if letter not in rules.features:
        return "n/a"
    if flag is None or flag is __import__("pandas").NA:
        return "not judged"
    return "pass" if int(flag) else "FAIL"


def _row_pattern(row, key: str, rules) -> str:
    """Regex of one table row as extracted: field, [feature, ] value, [± SE][, limit, result]."""
    letter = key[0]
    first = key == next(k for k in SUBFEATURES if k[0] == letter)
    se = row[f"{key}_se"]
    parts = [key]
    if first:
        parts.append(r"\s+".join(map(re.escape, NAMES[letter].split())))
    parts.append(re.escape(_value(key, row[key])))
    if se == se and se is not None:
        parts.append(re.escape(f"± {_num(se)}"))
    if first:
        flag = row[f"{letter}_pass"]
        parts += [re.escape(_limit(letter, rules)),
                  re.escape(_result(letter, None if flag is __import__("pandas").NA
                                    else flag, rules))]
    return r"\s*".join(parts)


def _check_page(text: str, row, rules) -> None:
    assert f"Ramp {row['ramp_id']}" in text
    assert f"status {row['status']}" in text
    for key in SUBFEATURES:
        pat = _row_pattern(row, key, rules)
        assert re.search(pat, text), f"{row['ramp_id']} {key}: /{pat}/ not on the page"
    failed = row["failed_features"] or ""
    if failed:
        for f in failed.split(","):
            assert f"{f} ({NAMES[f]})" in text
        why = text[text.index("why this status"):text.index("How this record was made")]
        for f in failed.split(","):
            assert re.search(rf"{f}=\d+\.\d\d [<>] ", why), (f, why)
    else:
        assert "failed features none" in text
    assert "not the stored" not in text  # the stored values give the stored status
    assert f"QC pass {'yes' if row['qc_pass'] else 'no'}" in text
    if row["qc_reasons"]:
        assert row["qc_reasons"][:60] in text
    assert f"processed_at {row['processed_at']}" in text
    assert f"rampgis version {row['rampgis_version']}" in text
    assert f"source tile {row['source']}" in text
    assert f"lon {row['lon']:.6f}, lat {row['lat']:.6f}" in text


def test_all_writes_one_page_per_ramp_and_an_index(all_report, small_gpkg, pdf_pages):
    res, out = all_report
    assert res.exit_code == 0, res.output
    ramps = read_ramps(small_gpkg)
    ids = ramps["ramp_id"].tolist()
    assert len(ids) == 6 and set(ramps["status"]) == {"compliant", "review", "non_compliant",
                                                    "qc_failed"}
    pages = pdf_pages(out / "all.pdf")
    assert len(pages) == len(ids)
    for i, rid in enumerate(ids):
        assert f"Ramp {rid}" in pages[i]
        assert sum(f"Ramp {rid}" in p for p in pages) == 1
        assert len(pypdf.PdfReader(out / f"{rid}.pdf").pages) == 1
    assert sorted(p.name for p in out.glob("*.pdf")) == sorted([*(f"{r}.pdf" for r in ids),
                                                                "all.pdf"])
    with open(out / "index.csv", newline="") as fh:
        index = list(csv.DictReader(fh))
    assert [r["ramp_id"] for r in index] == ids
    assert [r["status"] for r in index] == ramps["status"].tolist()
    assert [int(r["page"]) for r in index] == list(range(1, len(ids) + 1))
    assert [r["pdf"] for r in index] == [f"{r}.pdf" for r in ids]
    assert "6 ramp reports" in res.output


def test_every_value_limit_and_result_is_on_its_page(all_report, small_gpkg, pdf_pages):
    res, out = all_report
    assert res.exit_code == 0, res.output
    ramps = read_ramps(small_gpkg)
    rules = load_rules("caltrans")
    pages = pdf_pages(out / "all.pdf")
    n_null = 0
    for i in range(len(ramps)):
        row = ramps.iloc[i]
        _check_page(pages[i], row, rules)
        n_null += sum(row[k] != row[k] for k in SUBFEATURES)
        single = pdf_pages(out / f"{row['ramp_id']}.pdf")[0]
        _check_page(single, row, rules)
    assert n_null > 35  # the qc_failed ramp and the NULL warning surfaces were checked


def test_provenance_lines_show_the_run_metadata(copy_gpkg, invoke, pdf_pages, tmp_path):
    gpkg = copy_gpkg()
    meta = read_run_meta(gpkg)
    meta |= {"detector_sha256": "ab" * 32, "segmenter_sha256": "cd" * 32}
    write_run_meta(gpkg, meta)
    rid = read_ramps(gpkg)["ramp_id"].iloc[0]
    res = invoke([gpkg, "--ramp", rid, "-o", tmp_path / "one.pdf"])
    assert res.exit_code == 0, res.output
    (text,) = pdf_pages(tmp_path / "one.pdf")
    assert f"detector sha256 {'ab' * 32}" in text
    assert f"segmenter sha256 {'cd' * 32}" in text
    assert "rules caltrans: Caltrans DOT CEM-5773ADE" in text


def test_synthetic_run_without_models_says_no_hash(all_report, pdf_pages):
    _, out = all_report
    text = pdf_pages(out / "all.pdf")[0]
    assert "detector sha256 none recorded" in text
    assert "segmenter sha256 none recorded" in text


def test_one_ramp_one_page(small_gpkg, invoke, pdf_pages, tmp_path):
    ramps = read_ramps(small_gpkg)
    row = ramps[ramps["status"] == "non_compliant"].iloc[0]
    out = tmp_path / "sub" / "x.pdf"
    res = invoke([small_gpkg, "--ramp", row["ramp_id"], "-o", out])
    assert res.exit_code == 0, res.output
    pages = pdf_pages(out)
    assert len(pages) == 1
    _check_page(pages[0], row, load_rules("caltrans"))
    assert not list(out.parent.glob(".*part"))


def test_limits_follow_the_rules_field(copy_gpkg, set_rules_field, invoke, pdf_pages,
                                       tmp_path):
    gpkg = copy_gpkg()
    set_rules_field(gpkg, "ada2010")
    ramps = read_ramps(gpkg)
    row = ramps[ramps["status"] == "non_compliant"].iloc[0]
    res = invoke([gpkg, "--ramp", row["ramp_id"], "-o", tmp_path / "ada.pdf"])
    assert res.exit_code == 0, res.output
    (text,) = pdf_pages(tmp_path / "ada.pdf")
    ada = load_rules("ada2010")
    for letter in FEATURES:
        assert _limit(letter, ada) in text
    assert "≤ 8.33 %" in text and "≥ 36 in" in text
    assert "≤ 7.7 %" not in text and "≥ 49.75 in" not in text
    # F, H, M, N are not regulated by the 2010 ADA standards
    assert re.search(r"F1\s+gutter\s+slope\s+\S+ %.*?not regulated\s+n/a", text)
    assert "Measurements (ada2010 limits)" in text


def test_rules_option_overrides_the_field(small_gpkg, invoke, pdf_pages, tmp_path):
    rid = read_ramps(small_gpkg)["ramp_id"].iloc[0]
    res = invoke([small_gpkg, "--ramp", rid, "-o", tmp_path / "p.pdf", "--rules",
                  "prowag2023"])
    assert res.exit_code == 0, res.output
    (text,) = pdf_pages(tmp_path / "p.pdf")
    assert "≥ 48 in" in text and "≤ 8.3 %" in text and "≤ 7.7 %" not in text


def test_a_rule_set_of_its_own_asks_for_the_file(copy_gpkg, set_rules_field, invoke,
                                                 one_line_error, tmp_path):
    gpkg = copy_gpkg()
    set_rules_field(gpkg, "city_of_davis")
    rid = read_ramps(gpkg)["ramp_id"].iloc[0]
    err = one_line_error(invoke([gpkg, "--ramp", rid, "-o", tmp_path / "x.pdf"]))
    assert "'city_of_davis'" in err and "--rules" in err


def test_unknown_ramp_id_is_exit_2_naming_it(small_gpkg, invoke, one_line_error, tmp_path):
    err = one_line_error(invoke([small_gpkg, "--ramp", "nosuchramp", "-o",
                                 tmp_path / "x.pdf"]))
    assert "'nosuchramp'" in err and "ramp_id" in err
    assert not (tmp_path / "x.pdf").exists()


def test_not_a_rampgis_geopackage_is_exit_2(invoke, one_line_error, tmp_path):
    text = tmp_path / "notes.gpkg"
    text.write_text("not a database\n")
    err = one_line_error(invoke([text, "--all", "-o", tmp_path / "out"]))
    assert "notes.gpkg" in err and "not a GeoPackage" in err

    import geopandas as gpd
    from shapely.geometry import Point

    other = tmp_path / "other.gpkg"
    gpd.GeoDataFrame({"a": [1]}, geometry=[Point(0, 0)], crs="EPSG:32610").to_file(
        other, layer="roads")
    err = one_line_error(invoke([other, "--ramp", "x", "-o", tmp_path / "x.pdf"]))
    assert "other.gpkg" in err and "'ramps' missing" in err

    err = one_line_error(invoke([tmp_path / "missing.gpkg", "--all", "-o", tmp_path / "o"]))
    assert "missing.gpkg" in err


def test_unwritable_output_is_exit_2(small_gpkg, invoke, one_line_error, tmp_path):
    blocker = tmp_path / "a_file"
    blocker.write_text("")
    err = one_line_error(invoke([small_gpkg, "--all", "-o", blocker / "reports",
                                 "--no-progress"]))
    assert "cannot create the output folder" in err and "a_file" in err
    rid = read_ramps(small_gpkg)["ramp_id"].iloc[0]
    err = one_line_error(invoke([small_gpkg, "--ramp", rid, "-o", blocker / "r.pdf"]))
    assert "a_file" in err


@pytest.mark.parametrize("args", [[], ["--all", "--ramp", "x"]])
def test_ramp_or_all_exactly_one(small_gpkg, invoke, one_line_error, tmp_path, args):
    err = one_line_error(invoke([small_gpkg, *args, "-o", tmp_path / "o"]))
    assert "--ramp" in err and "--all" in err


def test_help_documents_every_option(invoke):
    res = invoke(["--help"])
    assert res.exit_code == 0
    for opt in ("--out", "--ramp", "--all", "--rules", "--combined", "--dpi", "--progress"):
        assert opt in res.output
