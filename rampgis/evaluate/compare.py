"""Agreement of rampgis records with an inspector's field sheet (the paper's evaluation).

Field sheet: a CSV, one row per ramp keyed by ``File Name`` (e.g.
``woodlandADA_r8_Left_GND_16.las``) or ``ramp_id``, with any of the columns A1 ... N2
(percent, inches; blank = not recorded). Records: ``rampgis measure --json`` files,
folders of them, or a GeoPackage ``ramps`` layer. A record matches a row by ``ramp_id``
== key, else ``ramp_id`` == the key's file stem, else its ``source`` basename / stem.

Computed as in Ghafourian et al. (2025), "Evaluation":

* per sub-feature, over matched ramps with a value on both sides (``qc_failed`` ramps
  left out; slopes unsigned): n, mean(auto - field), mean |auto - field|, min, max.
* per feature with a limit in the rule set and a column in the sheet, pass / fail on each
  side by the paper's rule: the worst sub-measurement (largest slope <= max, smallest
  length >= min) taken **over the sub-values present on both sides only**, so both
  sides judge the same reference lines. A ``qc_failed`` ramp, or a feature without such a
  pair, is *not compared* (coverage). A null auto value whose ``lower_bounds`` entry
  clears a ``min`` limit counts as that bound (a pass); bounds never enter the
  difference tables.
* *conflict*: auto pass != field pass; *unsafe*: field fails, auto passes. At margin p
  (delta = T p / 100) a conflict is forgiven when both worst values lie in
  [T - delta, T + delta]; agreement at p = 1 - conflicts / compared.
* beside the bare values, what the record's own verdict said of the feature
  (``auto_verdict``: ``fail`` when it is among the record's ``failed_features``,
  ``review`` among its ``review_features``, else ``pass``; empty when the record does
  not say, as a GeoPackage row of a ``review`` ramp does not): *unsafe_verdict* = field
  fails while the verdict passes the feature, i.e. what a user would have certified. A
  ramp the sheet fails somewhere and the record calls ``compliant`` is counted apart
  (``ramps_called_compliant_field_fails``).

>>> import pandas as pd
>>> field = pd.DataFrame({"A1": [7.6]}, index=pd.Index(["r1.las"], name="File Name"))
>>> rec = {"ramp_id": "r1", "status": "review", "measurements": {"A1": 7.9}}
>>> cmp = compare_records({"r1": rec}, field)
>>> cmp.summary["conflicts"], cmp.summary["agreement"]
({'0': 1, '5': 0, '10': 0}, {'0': 0.0, '5': 1.0, '10': 1.0})
"""

from __future__ import annotations

import json
import logging
import math
import os
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pandas as pd

from rampgis.errors import InputDataError, OutputError
from rampgis.evaluate.compare_inputs import (
    load_field_sheet,
    load_records,
    match_records,
    normalize_record,
)
from rampgis.measure.result import unit_of
from rampgis.rules import FEATURES, SUBFEATURES, RuleSet, load_rules

__all__ = [
    "DEFAULT_MARGINS", "Comparison", "load_records", "load_field_sheet", "compare_records",
    "write_comparison", "parse_margins", "unit_of_feature", "format_summary",
    "format_feature_table", "feature_verdict",
]

log = logging.getLogger(__name__)
log.addHandler(logging.NullHandler())

#: Tolerance margins (percent of a limit) of the paper.
DEFAULT_MARGINS: tuple[float, ...] = (0.0, 5.0, 10.0)

def unit_of_feature(letter: str, rules: RuleSet | None = None) -> str:
    """``"pct"`` or ``"in"``: from the rule (max = slope, min = length), else the form's.

    >>> unit_of_feature("A"), unit_of_feature("M")
    ('pct', 'in')
    """
    rule = rules.features.get(letter) if rules is not None else None
    return rule.unit if rule is not None else unit_of(letter)


def _m(margin: float) -> str:
    return f"{float(margin):g}"


def parse_margins(text: str | Iterable[float]) -> tuple[float, ...]:
    """Margins in percent from ``"0,5,10"`` or numbers: sorted, unique, in [0, 100).

    >>> parse_margins("10, 0,5")
    (0.0, 5.0, 10.0)
    """
    items = [t for t in text.split(",") if t.strip()] if isinstance(text, str) else list(text)
    try:
        vals = sorted({float(v) for v in items})
    except (TypeError, ValueError):
        raise InputDataError(f"margins {text!r}: give percentages like 0,5,10") from None
    if not vals or any(not 0.0 <= v < 100.0 or not math.isfinite(v) for v in vals):
        raise InputDataError(f"margins {text!r}: give percentages in [0, 100) like 0,5,10")
    return tuple(vals)


@dataclass
class Comparison:
    """Result of :func:`compare_records`; the tables are plain DataFrames.

    ``pairs``: matched ramp x sheet column (auto, field, diff = auto - field where
    ``compared``, lower_bound); ``subfeatures``: n, mean_diff, mean_abs_diff, min_diff,
    max_diff per sub-feature; ``assessments``: matched ramp x judged feature (worst values,
    pass per side, conflict, unsafe, ``conflict_<p>`` per margin, ``reason`` when not
    compared); ``features``: coverage, conflicts, unsafe, ``agreement_<p>`` and difference
    stats per feature; ``summary``: what ``summary.json`` holds; ``warnings``: lines for
    the user (records without a field row, rows without a record).
    """

    pairs: pd.DataFrame
    subfeatures: pd.DataFrame
    assessments: pd.DataFrame
    features: pd.DataFrame
    summary: dict
    rules: str
    margins: tuple[float, ...]
    matches: dict[str, str] = field(default_factory=dict)
    warnings: list[str] = field(default_factory=list)


def _some(xs: Sequence) -> str:
    return ", ".join(map(str, xs[:10])) + (" ..." if len(xs) > 10 else "")


def _diff_stats(d: pd.Series) -> dict:
    d = d.dropna()
    if d.empty:
        return {"n": 0, "mean_diff": np.nan, "mean_abs_diff": np.nan,
                "min_diff": np.nan, "max_diff": np.nan}
    return {"n": int(d.size), "mean_diff": float(d.mean()), "mean_abs_diff": float(d.abs().mean()),
            "min_diff": float(d.min()), "max_diff": float(d.max())}


def _build_pairs(match: dict[str, str], records: dict[str, dict], field: pd.DataFrame,
                 rules: RuleSet) -> pd.DataFrame:
    rows = []
    for key, rid in match.items():
        rec = records[rid]
        qc_failed = rec["status"] == "qc_failed"
        for sub in field.columns:
            unit = unit_of_feature(sub[0], rules)
            auto, fv = rec["measurements"].get(sub), float(field.at[key, sub])
            auto = np.nan if auto is None else (abs(auto) if unit == "pct" else auto)
            fv = abs(fv) if unit == "pct" else fv
            ok = not qc_failed and np.isfinite(auto) and np.isfinite(fv)
            rows.append({"ramp_id": rid, "field_key": key, "status": rec["status"],
                         "sub_feature": sub, "feature": sub[0], "unit": unit, "auto": auto,
                         "field": fv, "diff": round(auto - fv, 6) if ok else np.nan,
                         "lower_bound": rec["lower_bounds"].get(sub, np.nan), "compared": ok})
    return pd.DataFrame(rows, columns=["ramp_id", "field_key", "status", "sub_feature",
                                       "feature", "unit", "auto", "field", "diff",
                                       "lower_bound", "compared"])


def feature_verdict(rec: Mapping, letter: str) -> str:
    """What the record's verdict said of feature *letter*: ``fail``, ``review``,
    ``pass``, or ``""`` when the record does not tell.

    >>> rec = {"status": "review", "failed_features": [], "review_features": ["C"]}
    >>> feature_verdict(rec, "C"), feature_verdict(rec, "A")
    ('review', 'pass')
    >>> feature_verdict({"status": "review", "failed_features": ["A"]}, "B")
    ''
    """
    failed, review = rec.get("failed_features"), rec.get("review_features")
    if failed is not None and letter in failed:
        return "fail"
    if review is not None:
        return "review" if letter in review else "pass"
    return "pass" if rec.get("status") == "compliant" else ""


def _assess(pairs: pd.DataFrame, rules: RuleSet, judged: list[str],
            margins: tuple[float, ...], records: Mapping[str, Mapping] | None = None
            ) -> pd.DataFrame:
    rows = []
    for (rid, letter), grp in pairs[pairs.feature.isin(judged)].groupby(
            ["ramp_id", "feature"], sort=False):
        rule = rules.features[letter]
        row: dict = {"ramp_id": rid, "feature": letter, "compared": False, "reason": ""}
        auto, fld, from_bound = [], [], False
        for r in grp.itertuples():
            if not np.isfinite(r.field):
                continue
            if np.isfinite(r.auto):
                auto.append(r.auto)
                fld.append(r.field)
            elif rule.min is not None and np.isfinite(r.lower_bound) and r.lower_bound >= rule.min:
                auto.append(float(r.lower_bound))
                fld.append(r.field)
                from_bound = True
        if grp.status.iloc[0] == "qc_failed":
            row["reason"] = "qc_failed"
        elif not np.isfinite(grp.field.to_numpy(float)).any():
            row["reason"] = "no field value"
        elif not auto:
            row["reason"] = "no auto value"
        else:
            worst = max if rule.max is not None else min
            a, f, t = worst(auto), worst(fld), rule.limit
            a_ok = a <= t if rule.max is not None else a >= t
            f_ok = f <= t if rule.max is not None else f >= t
            row.update(compared=True, n_sub=len(auto), auto_worst=a, field_worst=f,
                       auto_from_bound=from_bound, auto_pass=a_ok, field_pass=f_ok,
                       conflict=a_ok != f_ok, unsafe=a_ok and not f_ok)
            verdict = feature_verdict(records[rid], letter) if records else ""
            row.update(auto_verdict=verdict, unsafe_verdict=verdict == "pass" and not f_ok)
            for p in margins:
                delta = abs(t) * p / 100.0
                inside = t - delta <= a <= t + delta and t - delta <= f <= t + delta
                row[f"conflict_{_m(p)}"] = (a_ok != f_ok) and not inside
        rows.append(row)
    cols = ["ramp_id", "feature", "compared", "reason", "n_sub", "auto_worst", "field_worst",
            "auto_from_bound", "auto_pass", "field_pass", "conflict", "unsafe",
            "auto_verdict", "unsafe_verdict", *(f"conflict_{_m(p)}" for p in margins)]
    return pd.DataFrame(rows).reindex(columns=cols)


def _feature_table(pairs: pd.DataFrame, assess: pd.DataFrame, rules: RuleSet,
                   margins: tuple[float, ...]) -> pd.DataFrame:
    rows = []
    for letter in FEATURES:
        fp = pairs[pairs.feature == letter]
        if fp.empty:
            continue
        rule = rules.features.get(letter)
        row: dict = {"feature": letter, "description": rule.description if rule else "",
                     "unit": unit_of_feature(letter, rules),
                     "rule": "" if rule is None else ("max" if rule.max is not None else "min"),
                     "limit": rule.limit if rule else np.nan}
        fa = assess[assess.feature == letter]
        comp = fa[fa.compared.astype(bool)]
        n = len(comp)
        row.update(n_compared=n, n_not_compared=len(fa) - n,
                   n_qc_failed=int((fa.reason == "qc_failed").sum()),
                   n_no_auto=int((fa.reason == "no auto value").sum()),
                   n_no_field=int((fa.reason == "no field value").sum()),
                   auto_fail=int((~comp.auto_pass.astype(bool)).sum()),
                   field_fail=int((~comp.field_pass.astype(bool)).sum()),
                   conflicts=int(comp.conflict.astype(bool).sum()),
                   unsafe=int(comp.unsafe.astype(bool).sum()),
                   unsafe_verdict=int(comp.unsafe_verdict.astype(bool).sum()))
        for p in margins:
            c = int(comp[f"conflict_{_m(p)}"].astype(bool).sum())
            row[f"conflicts_{_m(p)}"] = c
            row[f"agreement_{_m(p)}"] = 1.0 - c / n if n and rule else np.nan
        st = _diff_stats(fp.loc[fp.compared.astype(bool), "diff"])
        row.update({"n_pairs": st.pop("n"), **st})
        rows.append(row)
    return pd.DataFrame(rows)


def _nan_none(v):
    if isinstance(v, dict):
        return {k: _nan_none(x) for k, x in v.items()}
    if isinstance(v, (list, tuple)):
        return [_nan_none(x) for x in v]
    if isinstance(v, (float, np.floating)):
        return float(v) if math.isfinite(v) else None
    if isinstance(v, (np.integer, np.bool_)):
        return v.item()
    return v


def _summary(cmp_pairs: pd.DataFrame, assess: pd.DataFrame, records: dict, field: pd.DataFrame,
             match: dict, rules: RuleSet, margins: tuple[float, ...], subs: pd.DataFrame) -> dict:
    used = cmp_pairs[cmp_pairs.compared.astype(bool)]

    def group(mask, unit: str) -> dict:
        st = _diff_stats(used.loc[mask, "diff"])
        return {"n": st["n"], f"mean_diff_{unit}": st["mean_diff"],
                f"mean_abs_diff_{unit}": st["mean_abs_diff"]}

    slopes, lengths = group(used.unit == "pct", "pct"), group(used.unit == "in", "in")
    comp = assess[assess.compared.astype(bool)]
    n = len(comp)
    conflicts = {_m(p): int(comp[f"conflict_{_m(p)}"].astype(bool).sum()) for p in margins}
    unsafe = int(comp.unsafe.astype(bool).sum())
    known = comp[comp.auto_verdict.fillna("").astype(str) != ""]
    unsafe_verdict = int(known.unsafe_verdict.astype(bool).sum())
    field_fails = set(comp.loc[~comp.field_pass.astype(bool), "ramp_id"])
    called = sorted(r for r in field_fails if records[r]["status"] == "compliant")
    matched = set(match.values())
    return _nan_none({
        "rules": rules.name, "margins_pct": list(margins),
        "n_records": len(records), "n_field_rows": len(field),
        "n_ramps_matched": len(match),
        "n_qc_failed": sum(records[r]["status"] == "qc_failed" for r in matched),
        "matches": {str(k): v for k, v in match.items()},
        "unmatched_records": sorted(set(records) - matched),
        "unmatched_field_rows": [str(k) for k in field.index if k not in match],
        "n_pairs": len(used), "n_subfeatures": int((subs.n > 0).sum()),
        "slope_n": slopes["n"], "slope_mean_diff_pct": slopes["mean_diff_pct"],
        "slope_mean_abs_diff_pct": slopes["mean_abs_diff_pct"],
        "length_n": lengths["n"], "length_mean_diff_in": lengths["mean_diff_in"],
        "length_mean_abs_diff_in": lengths["mean_abs_diff_in"],
        "groups": {"width_CK": group(used.feature.isin(["C", "K"]), "in"),
                   "landing_depth_L": group(used.feature == "L", "in")},
        "features_judged": sorted(assess.feature.unique().tolist()),
        "n_assessments": len(assess), "n_compared": n, "n_not_compared": len(assess) - n,
        "coverage": n / len(assess) if len(assess) else math.nan,
        "conflicts": conflicts,
        "agreement": {k: (1.0 - c / n if n else math.nan) for k, c in conflicts.items()},
        "unsafe": unsafe, "unsafe_rate": unsafe / n if n else math.nan,
        "n_verdict_known": len(known), "unsafe_verdict": unsafe_verdict,
        "unsafe_verdict_rate": unsafe_verdict / len(known) if len(known) else math.nan,
        "n_ramps_field_fails": len(field_fails),
        "ramps_called_compliant_field_fails": called,
    })


def compare_records(
    records: Mapping[str, Mapping],
    field: pd.DataFrame,
    rules: str | os.PathLike | RuleSet = "caltrans",
    margins: Iterable[float] = DEFAULT_MARGINS,
    *,
    allow_missing: bool = False,
) -> Comparison:
    """Compare records with a field sheet: differences, pass / fail agreement, coverage.

    Parameters
    ----------
    records
        ``ramp_id`` -> record, as from :func:`load_records` (or raw record dicts).
    field
        A field sheet from :func:`load_field_sheet` (index = key, columns A1 ... N2).
    rules
        Rule set name, TOML path or :class:`~rampgis.rules.RuleSet`.
    margins
        Tolerance margins in percent of each limit (0 = the bare verdicts).
    allow_missing
        Accept field rows without a record (reported in ``warnings``).

    Returns
    -------
    Comparison

    Raises
    ------
    InputDataError
        No record matches any row, a field row has no record (unless *allow_missing*),
        or a match is ambiguous.
    """
    rule_set = rules if isinstance(rules, RuleSet) else load_rules(rules)
    margins = parse_margins(margins)
    recs = {str(rid): normalize_record(r, f"record {rid!r}") for rid, r in records.items()}
    recs = {r["ramp_id"]: r for r in recs.values()}
    src = field.attrs.get("source", "field sheet")
    subs_in = [c for c in field.columns if c in SUBFEATURES]
    if not subs_in:
        raise InputDataError(f"{src}: no A1 ... N2 column")
    field = field[subs_in].astype(float)
    match = match_records(recs, list(field.index))
    if not match:
        raise InputDataError(
            f"{src}: no record matches any field row (rows: {_some(list(field.index))}; "
            f"records: {_some(sorted(recs))}); key rows by ramp_id or by the ramp's File Name")
    missing = [str(k) for k in field.index if k not in match]
    warnings = []
    if missing:
        msg = f"{len(missing)} field row(s) have no record: {_some(missing)}"
        if not allow_missing:
            raise InputDataError(f"{src}: {msg}; give their records, fix the keys, "
                                 "or pass --allow-missing")
        warnings.append(msg)
    extra = sorted(set(recs) - set(match.values()))
    if extra:
        warnings.append(f"{len(extra)} record(s) have no field row: {_some(extra)}")
    for w in warnings:
        log.info(w)
    pairs = _build_pairs(match, recs, field, rule_set)
    judged = [f for f in FEATURES if f in rule_set.features and f in {s[0] for s in subs_in}]
    assess = _assess(pairs, rule_set, judged, margins, recs)
    sub_rows = []
    for sub in subs_in:
        sp = pairs[(pairs.sub_feature == sub) & pairs.compared.astype(bool)]
        sub_rows.append({"sub_feature": sub, "feature": sub[0],
                         "unit": unit_of_feature(sub[0], rule_set), **_diff_stats(sp["diff"])})
    subs = pd.DataFrame(sub_rows)
    feats = _feature_table(pairs, assess, rule_set, margins)
    summary = _summary(pairs, assess, recs, field, match, rule_set, margins, subs)
    return Comparison(pairs=pairs, subfeatures=subs, assessments=assess, features=feats,
                      summary=summary, rules=rule_set.name, margins=margins,
                      matches=dict(match), warnings=warnings)


def _fmt(v, spec: str) -> str:
    bad = v is None or (isinstance(v, float) and not math.isfinite(v))
    return "n/a" if bad else format(v, spec)


def format_summary(cmp: Comparison) -> str:
    """One line: ramps, sub-features, mean |d|, agreement per margin, unsafe, coverage."""
    s = cmp.summary
    qc = f" ({s['n_qc_failed']} qc_failed)" if s["n_qc_failed"] else ""
    agree = " ".join(f"{_fmt(a, '.2f')} ({k} %)" for k, a in s["agreement"].items())
    return (f"{s['n_ramps_matched']} ramps{qc}, {s['n_subfeatures']} sub-features: slopes mean "
            f"|d| {_fmt(s['slope_mean_abs_diff_pct'], '.2f')} pp, lengths mean |d| "
            f"{_fmt(s['length_mean_abs_diff_in'], '.1f')} in; agreement {agree}; unsafe "
            f"{s['unsafe']}/{s['n_compared']} (by verdict {s['unsafe_verdict']}/"
            f"{s['n_verdict_known']}; ramps the sheet fails called compliant "
            f"{len(s['ramps_called_compliant_field_fails'])}/{s['n_ramps_field_fails']}); "
            f"compared {s['n_compared']}/{s['n_assessments']}")


def format_feature_table(cmp: Comparison) -> str:
    """The per-feature results as a fixed-width text table (one row per feature)."""
    ms = [_m(p) for p in cmp.margins]
    head = ["feature", "unit", "limit", "compared", "not", "conflicts", "unsafe",
            "unsafe verdict", *(f"agree@{m}%" for m in ms), "mean d", "mean |d|"]
    lines = [head]
    for r in cmp.features.to_dict("records"):
        judged = r["feature"] in cmp.summary["features_judged"]
        limit = f"{'<=' if r['rule'] == 'max' else '>='}{r['limit']:g}" if r["rule"] else "-"
        cells = [str(r["n_compared"]), str(r["n_not_compared"]), str(r["conflicts"]),
                 str(r["unsafe"]), str(r["unsafe_verdict"]),
                 *(_fmt(r[f"agreement_{m}"], ".2f") for m in ms)]
        lines.append([r["feature"], "%" if r["unit"] == "pct" else "in", limit,
                      *(cells if judged else ["-"] * len(cells)),
                      _fmt(r["mean_diff"], ".2f"), _fmt(r["mean_abs_diff"], ".2f")])
    widths = [max(len(row[i]) for row in lines) for i in range(len(head))]
    return "\n".join("  ".join(c.rjust(w) if i else c.ljust(w)
                               for i, (c, w) in enumerate(zip(row, widths, strict=True)))
                     for row in lines)


def write_comparison(cmp: Comparison, out_dir: str | os.PathLike, *,
                     plots: bool = True) -> dict[str, Path]:
    """Write ``subfeatures.csv``, ``features.csv``, ``pairs.csv``, ``assessments.csv``,
    ``summary.json`` and (with *plots*) ``differences.png``, ``conflicts.png``,
    ``agreement.png`` into *out_dir*; returns name -> path.

    Raises
    ------
    OutputError
        The folder or a file cannot be written.
    """
    out = Path(out_dir)
    tables = {"subfeatures": cmp.subfeatures, "features": cmp.features, "pairs": cmp.pairs,
              "assessments": cmp.assessments}
    files = {f"{n}.csv": out / f"{n}.csv" for n in tables} | {"summary.json": out / "summary.json"}
    try:
        out.mkdir(parents=True, exist_ok=True)
        for name, table in tables.items():
            table.to_csv(files[f"{name}.csv"], index=False, float_format="%.6g")
        files["summary.json"].write_text(
            json.dumps(_nan_none(cmp.summary), indent=2, allow_nan=False) + "\n")
    except OSError as exc:
        raise OutputError(f"{out}: cannot write the comparison ({exc.strerror or exc}); "
                          "choose another -o folder") from None
    if plots:
        from rampgis.evaluate.compare_plots import plot_comparison

        files.update(plot_comparison(cmp, out))
    log.info("wrote %d files to %s", len(files), out)
    return files
