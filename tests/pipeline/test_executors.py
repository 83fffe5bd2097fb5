"""Same results on a Dask cluster as on the local pool; a killed run resumes exactly once."""

from __future__ import annotations

import os
import signal
import sqlite3
import subprocess
import sys
import time
from collections import Counter

import geopandas as gpd
import pytest

from rampgis.pipeline import assess

from .conftest import match_truth, split_tile


def _rows(path):
    r = gpd.read_file(path, layer="ramps")
    return sorted(zip(r["ramp_id"], r["status"], strict=True))


def test_dask_run_equals_pool_run(scene, tmp_path):
    distributed = pytest.importorskip("distributed")
    cx = scene.centres()[0, 0]
    split_tile(scene.tile, [cx], tmp_path / "split")
    pool_out = tmp_path / "pool.gpkg"
    pool = assess([tmp_path / "split"], pool_out, labels_from_classification=True, workers=1,
                  progress=False)
    dask_out = tmp_path / "dask.gpkg"
    with distributed.LocalCluster(n_workers=1, threads_per_worker=1, processes=False,
                                  dashboard_address=None) as cluster:
        res = assess([tmp_path / "split"], dask_out, labels_from_classification=True,
                     scheduler=cluster.scheduler_address, progress=False)
    assert res.exit_code == pool.exit_code == 0
    assert sorted(res.done) == sorted(pool.done)
    assert _rows(dask_out) == _rows(pool_out)
    assert len(_rows(pool_out)) == len(scene.truth)


def _tiles_written(path) -> int:
    if not path.exists():
        return 0
    try:
        con = sqlite3.connect(f"file:{path}?mode=ro", uri=True, timeout=5)
        try:
            return con.execute("SELECT count(*) FROM tiles").fetchone()[0]
        finally:
            con.close()
    except sqlite3.Error:
        return 0


def test_sigkill_mid_run_then_rerun_gives_every_ramp_once(scene, tmp_path):
    c = scene.centres()[:, 0]
    cuts = [c.min(), (c.min() + c.max()) / 2, c.max()]
    paths = split_tile(scene.tile, cuts, tmp_path / "tiles")
    out = tmp_path / "ramps.gpkg"
    cmd = [sys.executable, "-m", "rampgis.cli.main", "assess", str(tmp_path / "tiles"), "-o",
           str(out), "--labels-from-classification", "--workers", "1", "--no-progress"]
    proc = subprocess.Popen(cmd, start_new_session=True, stdout=subprocess.PIPE,
                            stderr=subprocess.STDOUT)
    try:
        deadline = time.monotonic() + 240
        while _tiles_written(out) < 1 and proc.poll() is None and time.monotonic() < deadline:
            time.sleep(0.05)
        assert proc.poll() is None, proc.stdout.read().decode()
        at_kill = _tiles_written(out)
        os.killpg(proc.pid, signal.SIGKILL)
        proc.wait(30)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait(30)
    assert 1 <= at_kill < len(paths)
    rerun = subprocess.run(cmd, capture_output=True, text=True, timeout=300)
    assert rerun.returncode == 0, rerun.stdout + rerun.stderr
    assert "already done" in rerun.stdout
    tiles = gpd.read_file(out, layer="tiles")
    assert sorted(tiles["source"]) == sorted(p.name for p in paths)
    assert set(tiles["status"]) == {"done"}
    ramps = gpd.read_file(out, layer="ramps")
    assert Counter(ramps["ramp_id"]).most_common(1)[0][1] == 1
    matched = match_truth(ramps, scene.truth, 1.0 / scene.unit_m)
    assert len(ramps) == len(scene.truth) and all(len(v) == 1 for v in matched.values())
    for layer in ("corners", "measure_lines"):
        rows = gpd.read_file(out, layer=layer)
        assert set(rows["ramp_id"]) == set(ramps["ramp_id"])
    again = subprocess.run(cmd, capture_output=True, text=True, timeout=120)
    assert again.returncode == 0 and "already complete" in again.stdout


def test_workers_share_the_cores_instead_of_each_taking_all(monkeypatch):
    """Processes started inside thread_env get N threads, torch included; variables the
    user set are kept, and the parent's environment is restored."""
    import multiprocessing as mp
    import os
    from concurrent.futures import ProcessPoolExecutor

    from rampgis.pipeline.run import THREAD_ENV_VARS, thread_env, worker_threads

    assert worker_threads(2, 2) == 1 and worker_threads(1, 4) == 4
    assert worker_threads(4, 16) == 4 and worker_threads(0, 3) == 3
    for k in THREAD_ENV_VARS:
        monkeypatch.delenv(k, raising=False)
    monkeypatch.setenv("OPENBLAS_NUM_THREADS", "7")
    import torch

    with ProcessPoolExecutor(1, mp_context=mp.get_context("spawn")) as pool:
        with thread_env(1):
            futs = {k: pool.submit(os.getenv, k) for k in THREAD_ENV_VARS}
        env = {k: f.result(timeout=120) for k, f in futs.items()}
        torch_threads = pool.submit(torch.get_num_threads).result(timeout=120)
    assert env == {"OMP_NUM_THREADS": "1", "OPENBLAS_NUM_THREADS": "7", "MKL_NUM_THREADS": "1"}
    assert torch_threads == 1
    assert "OMP_NUM_THREADS" not in os.environ and os.environ["OPENBLAS_NUM_THREADS"] == "7"
