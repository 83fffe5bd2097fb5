"""Exactly once: a tile killed half-way is removed on reopening and written again once."""

from __future__ import annotations

import dataclasses
import os
import pickle
import signal
import sqlite3
import subprocess
import sys
import textwrap
import time
from types import SimpleNamespace

import pyogrio
import pytest

from rampgis.gis.read import read_layer, read_ramps, validate
from rampgis.gis.rows import tile_frames
from rampgis.gis.schema import ATTRIBUTE_LAYERS, SOURCE_LAYERS
from rampgis.gis.write import InventoryWriter, recover


def _counts(path) -> dict[str, dict[str, int]]:
    """Rows per source of every layer."""
    con = sqlite3.connect(path)
    try:
        return {layer: dict(con.execute(f'SELECT source, count(*) FROM "{layer}" '
                                        "GROUP BY source").fetchall())
                for layer in (*SOURCE_LAYERS, "tiles")}
    finally:
        con.close()


def _rtree_consistent(path) -> None:
    con = sqlite3.connect(path)
    try:
        for layer in (*SOURCE_LAYERS, "tiles"):
            if layer in ATTRIBUTE_LAYERS:
                continue
            n_geom = con.execute(f'SELECT count(*) FROM "{layer}" WHERE geom IS NOT NULL')
            n_tree = con.execute(f'SELECT count(*) FROM "rtree_{layer}_geom"')
            assert n_geom.fetchone()[0] == n_tree.fetchone()[0], layer
            orphans = con.execute(f'SELECT count(*) FROM "rtree_{layer}_geom" WHERE id NOT IN '
                                  f'(SELECT fid FROM "{layer}")').fetchone()[0]
            assert orphans == 0, layer
    finally:
        con.close()


def test_partial_tile_is_removed_and_redone_once(fast_dir, ramp_results, tile_maker, crs,
                                                 run_meta):
    path = fast_dir / "inv.gpkg"
    done = tile_maker("a.laz", ramp_results[:1])
    half = tile_maker("b.laz", ramp_results)
    with InventoryWriter(path, crs=crs, run_meta=run_meta) as w:
        w.write_tile(done)
        # the run dies after two of b's layers: rows without their tiles row
        frames = tile_frames(half, w.crs, w._to_lonlat, "2026-01-01T00:00:00Z")
        for layer in ("ramps", "corners"):
            pyogrio.write_dataframe(frames[layer], path, layer=layer, append=True)
    before = _counts(path)
    assert before["ramps"]["b.laz"] == 3 and "b.laz" not in before["tiles"]

    w = InventoryWriter(path, crs=crs, run_meta=run_meta)
    assert w.recovered == {"ramps": 3, "corners": before["corners"]["b.laz"]}
    assert w.finished_sources() == {"a.laz": "done"}
    after = _counts(path)
    assert all("b.laz" not in after[layer] for layer in after)
    assert after["ramps"] == {"a.laz": 1}
    assert validate(path)["ramps"] == 1           # GDAL's cached feature count agrees
    _rtree_consistent(path)
    w.write_tile(half)
    w.close()
    df = read_ramps(path)
    assert df.ramp_id.value_counts().max() == 1 and len(df) == 4
    assert recover(path) == {}
    again = _counts(path)
    assert again["corners"]["b.laz"] == before["corners"]["b.laz"]
    assert again["measure_lines"]["b.laz"] == sum(len(r.record["lines"]) for r in ramp_results)


_CHILD = textwrap.dedent("""
    import pickle, sys
    import pyogrio
    from rampgis.gis.write import InventoryWriter

    path, pkl, n_tiles = sys.argv[1], sys.argv[2], int(sys.argv[3])
    with open(pkl, "rb") as fh:
        tiles, crs, meta = pickle.load(fh)
    real = pyogrio.write_dataframe

    def noisy(df, target, layer, **kw):
        src = df["source"].iloc[0] if len(df) and "source" in df else "-"
        print(f"begin {layer} {src}", flush=True)
        real(df, target, layer=layer, **kw)
        print(f"end {layer} {src}", flush=True)

    pyogrio.write_dataframe = noisy
    with InventoryWriter(path, crs=crs, run_meta=meta) as w:
        print("recovered", sum(w.recovered.values()), flush=True)
        done = w.finished_sources()
        for t in tiles[:n_tiles]:
            if t.source not in done:
                w.write_tile(t)
    print("finished", flush=True)
""")


def _run_until(args, stop, timeout=60.0):
    """Run the writer child; SIGKILL it right after a line for which *stop* is true."""
    proc = subprocess.Popen([sys.executable, "-c", _CHILD, *args], stdout=subprocess.PIPE,
                            text=True, cwd=os.getcwd())
    lines = []
    deadline = time.monotonic() + timeout
    try:
        for line in proc.stdout:
            lines.append(line.strip())
            if stop is not None and stop(lines[-1], lines):
                proc.send_signal(signal.SIGKILL)
                break
            assert time.monotonic() < deadline, "writer child hangs"
        proc.wait(timeout=timeout)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    return proc.returncode, lines


def test_sigkilled_writer_resumes_without_duplicates(fast_dir, ramp_results, tile_maker, crs,
                                                     run_meta):
    path = fast_dir / "inv.gpkg"
    n_tiles = 14
    tiles = [tile_maker(f"t{i:03d}.laz", ramp_results[: i % 4],
                        status="failed" if i % 7 == 3 else "done") for i in range(n_tiles)]
    # the child needs only the records: it then starts without the measuring code
    light = [dataclasses.replace(t, ramps=[
        dataclasses.replace(r, result=SimpleNamespace(record=r.result.record,
                                                      measurements=None))
        for r in t.ramps]) for t in tiles]
    pkl = fast_dir / "tiles.pkl"
    with open(pkl, "wb") as fh:
        pickle.dump((light, crs, run_meta), fh)
    args = [str(path), str(pkl), str(n_tiles)]

    def begins(layer, k):
        """Stop at the k-th 'begin <layer>' line of this run."""
        def stop(line, lines):
            return (line.startswith(f"begin {layer} t")
                    and sum(s.startswith(f"begin {layer} t") for s in lines) == k)
        return stop

    kills = [begins("measure_lines", 2), begins("tiles", 2), begins("detections", 1)]
    recovered = []
    for stop in kills:
        rc, lines = _run_until(args, stop)
        assert rc == -signal.SIGKILL, lines[-5:]
        assert "finished" not in lines
        # reopen after the kill: every committed tile complete, nothing twice
        w = InventoryWriter(path, crs=crs, run_meta=run_meta)
        w.close()
        recovered.append(sum(w.recovered.values()))
        c = _counts(path)
        assert all(set(c[layer]) <= set(c["tiles"]) for layer in SOURCE_LAYERS)
        assert read_ramps(path).ramp_id.value_counts().max() == 1
        _rtree_consistent(path)
    rc, lines = _run_until(args, None)
    assert rc == 0 and lines[-1] == "finished"
    # a kill during a data layer leaves rows that the next open removes
    assert recovered[0] > 0 and recovered[2] > 0

    ramps = read_ramps(path)
    expect = {f"t{i:03d}.laz/{j}" for i in range(n_tiles) for j in range(i % 4)}
    assert ramps.ramp_id.value_counts().max() == 1
    assert set(ramps.ramp_id) == expect
    tiles_df = read_layer(path, "tiles")
    assert sorted(tiles_df.source) == [t.source for t in tiles]
    assert dict(zip(tiles_df.source, tiles_df.status, strict=True)) == {
        t.source: t.status for t in tiles}
    c = _counts(path)
    for t in tiles:
        n_corners = sum(sum(v is not None for v in r.result.record["corners"].values())
                        for r in t.ramps)
        n_lines = sum(len(r.result.record["lines"]) for r in t.ramps)
        assert c["corners"].get(t.source, 0) == n_corners, t.source
        assert c["measure_lines"].get(t.source, 0) == n_lines, t.source
        assert c["detections"].get(t.source, 0) == len(t.detections), t.source
    counts = validate(path)
    assert counts["ramps"] == len(expect) and counts["tiles"] == n_tiles
    _rtree_consistent(path)


@pytest.mark.parametrize("layer", ["ramps", "detections"])
def test_rows_without_source_are_removed(fast_dir, ramp_results, tile_maker, crs, run_meta,
                                         layer):
    path = fast_dir / "inv.gpkg"
    with InventoryWriter(path, crs=crs, run_meta=run_meta) as w:
        w.write_tile(tile_maker("a.laz", ramp_results[:1]))
    row = read_layer(path, layer).iloc[:1].copy()
    row["source"] = None
    pyogrio.write_dataframe(row, path, layer=layer, append=True)
    assert recover(path) == {layer: 1}
    assert len(read_layer(path, layer)) == 1


_KILLED_MID_TRANSACTION = textwrap.dedent("""
    import os, signal, sqlite3, sys
    con = sqlite3.connect(sys.argv[1], isolation_level=None)
    con.execute("PRAGMA cache_size = 1")
    con.execute("BEGIN")
    for layer in ("corners", "measure_lines", "ramps", "tiles"):
        con.execute(f'DELETE FROM "{layer}"')
    os.kill(os.getpid(), signal.SIGKILL)
""")


def test_hot_journal_of_a_killed_transaction_is_rolled_back(fast_dir, ramp_results,
                                                            tile_maker, crs, run_meta):
    path = fast_dir / "inv.gpkg"
    with InventoryWriter(path, crs=crs, run_meta=run_meta) as w:
        w.write_tile(tile_maker("a.laz", ramp_results))
    before = _counts(path)
    proc = subprocess.run([sys.executable, "-c", _KILLED_MID_TRANSACTION, str(path)])
    assert proc.returncode == -signal.SIGKILL
    assert path.with_name(path.name + "-journal").exists()
    w = InventoryWriter(path, crs=crs, run_meta=run_meta)
    w.close()
    assert w.recovered == {} and w.finished_sources() == {"a.laz": "done"}
    assert _counts(path) == before
    assert not path.with_name(path.name + "-journal").exists()
    _rtree_consistent(path)
