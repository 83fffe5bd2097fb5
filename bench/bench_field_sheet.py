"""The real ramps with an inspector's field sheet, measured two ways and compared.

For every crop of the field-sheet folder (default ``../shared/data/real_measured``,
with its ``manual_measurements.csv``):

* ``human``: the crop's hand labels, ``process_ramp`` as ``rampgis measure`` runs it
  (outline settled on the labels);
* ``segmenter``: the labels 120-125 reset to ground and given again by the shipped
  segmenter (``segment_tile``; or the weights of ``--segmenter``), measured as
  ``rampgis assess`` does
  (``outline_from_labels="auto"``).

Each set of records goes through :func:`rampgis.evaluate.compare.compare_records`
(what ``rampgis compare`` prints) and the script prints, side by side, the mean |auto -
field| per feature family, the agreement at 0 / 5 / 10 % margins, the features the
field fails and rampgis passes (by value, and by the record's verdict), the number
compared, and the time per ramp.

Usage::

    python bench/bench_field_sheet.py [FOLDER] [--out DIR] [--segmenter WEIGHTS]

``--out`` also writes each set's records (JSON) and its ``rampgis compare`` folder.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np

DEFAULT = Path(__file__).resolve().parents[2] / "shared" / "data" / "real_measured"
FAMILIES = ("A", "B", "C", "D", "E", "F", "G", "H", "I", "J", "K", "L", "M", "N")


def _records(folder: Path, mode: str, segmenter: str = "segmenter"
             ) -> tuple[dict, list[float]]:
    from rampgis.io import read_tile
    from rampgis.measure.process import process_ramp
    from rampgis.ramp import RAMP_CODES, LabeledRamp

    recs, times = {}, []
    seg = None
    if mode == "segmenter":
        from rampgis.segment.infer import load_segmenter, segment_tile

        seg = load_segmenter(segmenter)
    for path in sorted(folder.glob("*.las")):
        tile = read_tile(path)
        t0 = time.perf_counter()
        if seg is not None:
            cls = tile.classification.copy()
            cls[np.isin(cls, RAMP_CODES)] = 2
            tile.classification = cls
            tile = segment_tile(tile, model=seg)
            outline = "auto"
        else:
            outline = True
        res = process_ramp(LabeledRamp.from_tile(tile, ramp_id=path.stem), "caltrans",
                           outline_from_labels=outline)
        times.append(time.perf_counter() - t0)
        recs[path.stem] = res.record
    return recs, times


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("folder", nargs="?", type=Path, default=DEFAULT)
    ap.add_argument("--out", type=Path, default=None)
    ap.add_argument("--segmenter", default="segmenter",
                    help="segmenter weights for the segmenter column (default: shipped)")
    args = ap.parse_args()
    from rampgis.evaluate.compare import compare_records, load_field_sheet, write_comparison

    sheet = args.folder / "manual_measurements.csv"
    if not sheet.is_file():
        raise SystemExit(f"{sheet}: not found (pass the field-sheet folder)")
    field = load_field_sheet(sheet)
    rows = {}
    for mode in ("human", "segmenter"):
        recs, times = _records(args.folder, mode, args.segmenter)
        cmp = compare_records(recs, field, "caltrans")
        if args.out is not None:
            out = args.out / mode
            (out / "records").mkdir(parents=True, exist_ok=True)
            for rid, rec in recs.items():
                (out / "records" / f"{rid}.json").write_text(
                    json.dumps(rec, indent=1, allow_nan=False))
            write_comparison(cmp, out / "compare")
        pairs = cmp.pairs[cmp.pairs.compared.astype(bool)]
        fam = {f: pairs[pairs.feature == f]["diff"].abs() for f in FAMILIES}
        slopes = pairs[pairs.unit == "pct"]["diff"].abs()
        lengths = pairs[pairs.unit == "in"]["diff"].abs()
        s = cmp.summary
        rows[mode] = {
            **{f: (float(v.mean()) if len(v) else float("nan"), len(v)) for f, v in fam.items()},
            "slopes": (float(slopes.mean()), len(slopes)),
            "lengths": (float(lengths.mean()), len(lengths)),
            "agreement": s.get("agreement"),
            "unsafe": (s.get("unsafe"), s.get("n_compared")),
            "unsafe_verdict": (s.get("unsafe_verdict"), s.get("n_verdict_known")),
            "called_compliant": (len(s.get("ramps_called_compliant_field_fails") or []),
                                 s.get("n_ramps_field_fails")),
            "statuses": {k: r["status"] for k, r in recs.items()},
            "time": float(np.median(times)),
        }
    print(f"{len(field)} ramps, field sheet {sheet}")
    print(f"{'':>22} {'human labels':>16} {'segmenter labels':>18}")
    for key in ("slopes", "lengths", *FAMILIES):
        cells = []
        for mode in ("human", "segmenter"):
            v, n = rows[mode][key]
            cells.append(f"{v:6.2f} ({n:>2})" if n else f"{'-':>6} ( 0)")
        unit = "in" if key in ("lengths", "C", "K", "L", "M", "N") else "pp"
        print(f"{key + ' mean |d| ' + unit:>22} {cells[0]:>16} {cells[1]:>18}")
    for mode in ("human", "segmenter"):
        r = rows[mode]
        ag = r["agreement"] or {}
        print(f"{mode:>10}: agreement " + " / ".join(f"{v:.2f}" for v in ag.values())
              + f" at {' / '.join(ag)} % margin; field fails, rampgis passes "
              f"{r['unsafe'][0]}/{r['unsafe'][1]} (its verdict passes "
              f"{r['unsafe_verdict'][0]}/{r['unsafe_verdict'][1]}; failing ramps called "
              f"compliant {r['called_compliant'][0]}/{r['called_compliant'][1]}); "
              f"median {r['time']:.2f} s per ramp")
        print(f"{'':>12}statuses: " + ", ".join(f"{k}: {v}" for k, v in r["statuses"].items()))
    print("  d = auto - field per sub-measurement (A1 with A1); (n) = values compared")


if __name__ == "__main__":
    main()
