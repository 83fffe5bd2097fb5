"""Running the tile tasks on a process pool or a Dask cluster, with one writer.

:func:`assess` indexes the inputs, opens the output (skipping tiles it already holds),
submits :func:`rampgis.pipeline.tasks.process_tile` for every remaining tile and hands
each finished :class:`~rampgis.gis.schema.TileResult` to the single
:class:`~rampgis.gis.write.InventoryWriter` in this process, as it arrives.
"""

from __future__ import annotations

import contextlib
import logging
import os
import time
from collections import Counter
from collections.abc import Callable, Iterable, Iterator, Sequence
from dataclasses import dataclass, field
from pathlib import Path

from rampgis.errors import InputDataError, OutputError
from rampgis.pipeline.tasks import RunOptions, failed_result, process_tile
from rampgis.pipeline.tiles import TileIndex, build_tile_index, discover_tiles

__all__ = ["RunSummary", "assess", "run_meta", "start_pool", "iter_pool", "iter_dask",
           "worker_threads", "thread_env", "THREAD_ENV_VARS"]

log = logging.getLogger(__name__)
log.addHandler(logging.NullHandler())

#: Order in which stage times are reported.
STAGES: tuple[str, ...] = ("read", "detect", "cluster", "crop", "segment", "measure")


@dataclass
class RunSummary:
    """What a run did.

    Attributes
    ----------
    output : Path
    n_tiles : int
        Tiles found in the inputs.
    done, failed : list of str
        Tiles finished or failed in this run (by ``source``).
    skipped : list of str
        Tiles the output already held as done (not run again).
    errors : dict of str to str
        Error of each failed tile.
    ramps : Counter
        Ramps written in this run, by status.
    n_points : int
        Points read in this run.
    stage_s : dict of str to float
        Seconds per stage, summed over the tiles of this run.
    elapsed_s : float
        Wall time of the run.
    already_complete : bool
        The output already held every tile as done; nothing ran.
    """

    output: Path
    n_tiles: int = 0
    done: list[str] = field(default_factory=list)
    failed: list[str] = field(default_factory=list)
    skipped: list[str] = field(default_factory=list)
    errors: dict[str, str] = field(default_factory=dict)
    ramps: Counter = field(default_factory=Counter)
    n_points: int = 0
    stage_s: dict[str, float] = field(default_factory=dict)
    elapsed_s: float = 0.0
    already_complete: bool = False

    @property
    def exit_code(self) -> int:
        """0 when every tile is done, 1 when any failed."""
        return 1 if self.failed else 0

    def add(self, result) -> None:
        """Count one finished tile."""
        if result.status == "done":
            self.done.append(result.source)
        else:
            self.failed.append(result.source)
            self.errors[result.source] = result.error or "failed"
        self.n_points += int(result.n_points)
        for row in result.ramps:
            self.ramps[row.result.verdict.status] += 1
        for k, v in (result.stage_s or {}).items():
            self.stage_s[k] = self.stage_s.get(k, 0.0) + float(v)

    def lines(self) -> list[str]:
        """The run summary as text lines."""
        if self.already_complete:
            return [f"{self.output}: already complete ({len(self.skipped)} tile(s) done); "
                    "nothing to do (use --overwrite to run again)"]
        n_ramps = sum(self.ramps.values())
        by_status = ", ".join(f"{n} {s}" for s, n in sorted(self.ramps.items())) or "none"
        out = [
            f"{len(self.done)} tile(s) done, {len(self.failed)} failed"
            + (f", {len(self.skipped)} already done" if self.skipped else "")
            + f" of {self.n_tiles}; {n_ramps} ramp(s): {by_status}",
        ]
        rate = self.n_points / self.elapsed_s if self.elapsed_s > 0 else 0.0
        stages = [f"{k} {self.stage_s[k]:.1f}s" for k in STAGES if k in self.stage_s]
        stages += [f"{k} {v:.1f}s" for k, v in self.stage_s.items() if k not in STAGES]
        out.append(f"time {self.elapsed_s:.1f}s ({self.n_points:,} points, {rate:,.0f} points/s)"
                   + (f"; stages: {', '.join(stages)}" if stages else ""))
        for source in self.failed:
            out.append(f"failed {source}: {self.errors.get(source, '')}")
        out.append(f"written to {self.output}")
        return out


def _weights_sha(weights: str, kind: str) -> str:
    from rampgis.weights import SHIPPED, sha256_file, shipped_path

    if weights == kind:
        return SHIPPED[kind]
    p = Path(weights)
    if not p.is_file():
        from rampgis.errors import WeightsError

        raise WeightsError(f"{weights}: no such weights file; give a .pt file or '{kind}'")
    return sha256_file(p) if p != shipped_path(kind) else SHIPPED[kind]


def _detector_calibration(weights: str) -> dict | None:
    """The score calibration stored with the detector weights (``None`` without one)."""
    from rampgis.weights import read_metadata, shipped_path

    path = shipped_path("detector") if weights == "detector" else Path(weights)
    return read_metadata(path).get("calibration")


def run_meta(options: RunOptions, output: Path) -> dict:
    """The run's metadata for the writer: rules, weights, version, parameters, stages."""
    from rampgis import __version__
    from rampgis.pipeline.labels import CLUSTER_CELL_M, CLUSTER_CODES, MIN_RAMP_AREA_M2
    from rampgis.pipeline.tasks import _rules

    rules = _rules(options)
    det_sha = seg_sha = None
    if not options.labels_from_classification:
        det_sha = _weights_sha(options.weights_detector, "detector")
        seg_sha = _weights_sha(options.weights_segmenter, "segmenter")
    crop = {"type": "rampgis.crop", "grow": options.grow, "min_margin_m": options.min_margin_m,
            "mosaic": True}
    if options.labels_from_classification:
        find = [{"type": "rampgis.labels_from_classification", "codes": list(CLUSTER_CODES),
                 "eps_m": options.cluster_eps_m, "cell_m": CLUSTER_CELL_M,
                 "min_area_m2": MIN_RAMP_AREA_M2}, crop]
    else:
        cal = _detector_calibration(options.weights_detector)
        thr = options.score_threshold
        if thr is None:
            thr = cal["threshold"] if cal is not None else 0.3
        find = [{"type": "rampgis.detect", "weights": options.weights_detector,
                 "sha256": det_sha, "score_threshold": thr,
                 "calibration": None if cal is None else {
                     k: cal[k] for k in ("method", "raw", "calibrated", "threshold")}},
                crop,
                {"type": "rampgis.segment", "weights": options.weights_segmenter,
                 "sha256": seg_sha}]
    stages = [
        {"type": "readers.las", "crs": options.crs},
        *find,
        {"type": "rampgis.measure", "rules": rules.name},
        {"type": "writers.gpkg", "filename": str(output)},
    ]
    return {
        "rules": rules.name,
        "detector_sha256": det_sha,
        "segmenter_sha256": seg_sha,
        "rampgis_version": __version__,
        "parameters": {
            "crs": options.crs,
            "labels_from_classification": options.labels_from_classification,
            "score_threshold": options.score_threshold,
            "grow": options.grow,
            "min_margin_m": options.min_margin_m,
            "cluster_eps_m": options.cluster_eps_m,
            "ramp_id": f"geohash{options.geohash_precision}",
        },
        "stages": stages,
    }


# ----------------------------------------------------------------------------- executors


#: Environment variables that size the thread pools of BLAS, OpenMP and torch.
THREAD_ENV_VARS: tuple[str, ...] = ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS",
                                    "MKL_NUM_THREADS")


def worker_threads(workers: int, cpus: int | None = None) -> int:
    """Threads each of *workers* processes may use so that together they fill *cpus*.

    >>> worker_threads(2, 2), worker_threads(1, 8), worker_threads(3, 8), worker_threads(9, 4)
    (1, 8, 2, 1)
    """
    cpus = cpus or os.cpu_count() or 1
    return max(1, cpus // max(1, workers))


@contextlib.contextmanager
def thread_env(threads: int):
    """Set :data:`THREAD_ENV_VARS` to *threads* (those the user has not set) for the
    processes started inside the block, so N workers do not each start a thread per
    core (on two cores, two workers' torch and BLAS threads otherwise fight)."""
    saved = {k: os.environ.get(k) for k in THREAD_ENV_VARS}
    try:
        for k in THREAD_ENV_VARS:
            if saved[k] is None:
                os.environ[k] = str(int(threads))
        yield
    finally:
        for k, v in saved.items():
            if v is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = v


def start_pool(workers: int, options: RunOptions | None = None):
    """A local process pool of *workers* processes (``spawn``: no inherited threads or
    torch state), each with ``cpu_count // workers`` BLAS / OpenMP / torch threads
    (:func:`worker_threads`; variables the user set are kept).

    With *options* every worker is started now and loads its modules and models
    (:func:`~rampgis.pipeline.tasks.warm_worker`) while this process goes on (about
    3 s of imports a worker that would otherwise come after this process's own).
    """
    import multiprocessing as mp
    from concurrent.futures import ProcessPoolExecutor

    pool = ProcessPoolExecutor(max_workers=workers, mp_context=mp.get_context("spawn"))
    if options is not None:
        from rampgis.pipeline.tasks import warm_worker

        with thread_env(worker_threads(workers)):
            for _ in range(workers):  # a worker is spawned for each task submitted
                pool.submit(warm_worker, options)
    return pool


def iter_pool(paths: Sequence[str], index: TileIndex, options: RunOptions,
              workers: int, pool=None) -> Iterator:
    """TileResults as they finish, from a local process pool of *workers* processes
    (:func:`start_pool`; or *pool*, already started by it). The pool is shut down at
    the end."""
    from concurrent.futures import as_completed

    pool = start_pool(workers) if pool is None else pool
    ok = False
    try:
        with thread_env(worker_threads(workers)):
            # workers are spawned as tasks are submitted, with this environment
            futures = {pool.submit(process_tile, p, index, options): p for p in paths}
        for fut in as_completed(futures):
            yield _result_of(fut, futures[fut], index)
        ok = True
    finally:
        # on an interrupt, drop queued tiles instead of waiting for them
        pool.shutdown(wait=ok, cancel_futures=not ok)


def iter_dask(paths: Sequence[str], index: TileIndex, options: RunOptions,
              scheduler) -> Iterator:
    """TileResults as they finish, from a Dask cluster (address or ``distributed.Client``)."""
    try:
        from distributed import Client, as_completed
    except ImportError as exc:  # pragma: no cover
        raise InputDataError("--scheduler needs dask.distributed; pip install "
                             "'dask[distributed]'") from exc
    own = not isinstance(scheduler, Client)
    try:
        client = Client(scheduler, timeout="20s") if own else scheduler
    except (OSError, TimeoutError) as exc:
        raise InputDataError(f"--scheduler {scheduler}: cannot reach the Dask scheduler "
                             f"({exc})") from exc
    try:
        idx = client.scatter(index, broadcast=True)
        futures = {}
        for p in paths:
            fut = client.submit(process_tile, p, idx, options, pure=False,
                                key=f"rampgis-tile-{Path(p).name}-{os.urandom(4).hex()}")
            futures[fut] = p
        for fut in as_completed(list(futures)):
            yield _result_of(fut, futures[fut], index)
    finally:
        if own:
            client.close()


def _result_of(fut, path: str, index: TileIndex):
    """The future's TileResult, or a failed one when the task itself could not run."""
    info = next((t for t in index.tiles if t.path == path), None)
    try:
        return fut.result()
    except Exception as exc:  # a worker died or the result could not come back
        log.warning("%s: task failed (%s)", path, exc)
        return failed_result(info or path, f"{path}: the worker failed ({type(exc).__name__}: "
                             f"{exc})")


# ----------------------------------------------------------------------------- assess


def _check_output(output: Path) -> None:
    parent = output.parent if str(output.parent) else Path(".")
    if output.exists() and output.is_dir():
        raise OutputError(f"{output}: is a folder; give a .gpkg file name")
    if not parent.exists():
        raise OutputError(f"{output}: folder {parent} does not exist; create it first")
    if not os.access(parent, os.W_OK) or (output.exists() and not os.access(output, os.W_OK)):
        raise OutputError(f"{output}: cannot write there (permission denied); choose a writable "
                          "place")


def assess(
    inputs: Iterable[str | os.PathLike],
    output: str | os.PathLike,
    *,
    rules: str = "caltrans",
    crs: str | None = None,
    workers: int | None = None,
    scheduler=None,
    labels_from_classification: bool = False,
    weights_detector: str = "detector",
    weights_segmenter: str = "segmenter",
    overwrite: bool = False,
    progress: bool = True,
    on_result: Callable | None = None,
    max_points_in_memory: int | None = None,
) -> RunSummary:
    """Find, measure and judge every curb ramp of a set of tiles into one GeoPackage.

    Parameters
    ----------
    inputs
        LAS/LAZ/COPC files or folders of them.
    output
        The inventory GeoPackage (layers ``ramps``, ``corners``, ``measure_lines``,
        ``detections``, ``tiles``).
    rules
        ``caltrans``, ``ada2010``, ``prowag2023`` or a TOML rule file.
    crs
        CRS of tiles that lack one (overrides every file's when given).
    workers
        Processes of the local pool (default: the CPU count). Ignored with *scheduler*.
    scheduler
        A Dask scheduler address (``tcp://host:port``) or a ``distributed.Client``: the
        same tasks run there instead of the local pool.
    labels_from_classification
        The tiles' classification already holds component codes 120-125: ramps are its
        clusters, no model runs.
    weights_detector, weights_segmenter
        Weights files or the shipped kinds ``detector`` / ``segmenter``.
    overwrite
        Replace an existing output instead of resuming it.
    progress
        Show a progress bar (tiles, ramps, points/s, ETA).
    on_result
        Called with each TileResult after it is written.
    max_points_in_memory
        Tiles with more points are streamed instead of loaded whole (see
        :attr:`~rampgis.pipeline.tasks.RunOptions.max_points_in_memory`; default 12 M).

    Returns
    -------
    RunSummary

    Raises
    ------
    InputDataError, CRSError, OutputError, RuleSetError, WeightsError
        Bad input (no tiles, no CRS anywhere, an unwritable output, bad rules or
        weights); a bad *tile* is not raised but reported as a failed tile.
    """
    t0 = time.perf_counter()
    output = Path(output)
    if workers is not None and workers < 1:
        raise InputDataError(f"--workers must be at least 1, got {workers}")
    if max_points_in_memory is not None and max_points_in_memory < 1:
        raise InputDataError(f"--max-points-in-memory must be at least 1, got "
                             f"{max_points_in_memory}")
    options = RunOptions(rules=str(rules), crs=crs,
                         labels_from_classification=bool(labels_from_classification),
                         weights_detector=str(weights_detector),
                         weights_segmenter=str(weights_segmenter),
                         **({} if max_points_in_memory is None else
                            {"max_points_in_memory": int(max_points_in_memory)}))
    paths = discover_tiles(inputs)
    _check_output(output)
    index = build_tile_index(paths, crs=crs)
    meta = run_meta(options, output)
    n_workers = min(workers or os.cpu_count() or 1, sum(t.ok for t in index.tiles))
    pool = None
    if scheduler is None and n_workers > 1 and (overwrite or not output.exists()):
        # a fresh run: the workers start now, their imports beside the writer's
        pool = start_pool(n_workers, options)
    try:
        return _assess(index, output, options, meta, overwrite=overwrite, progress=progress,
                       on_result=on_result, scheduler=scheduler, workers=workers,
                       pool=(n_workers, pool), t0=t0)
    finally:
        if pool is not None:  # (iter_pool has shut it down unless the run stopped early)
            pool.shutdown(wait=False, cancel_futures=True)


def _assess(index: TileIndex, output: Path, options: RunOptions, meta: dict, *,
            overwrite: bool, progress: bool, on_result, scheduler, workers: int | None,
            pool: tuple, t0: float) -> RunSummary:
    """:func:`assess` once the inputs are indexed: open the output, run, write."""
    from rampgis.gis.write import InventoryWriter

    summary = RunSummary(output=output, n_tiles=len(index))
    with InventoryWriter(output, crs=index.crs, run_meta=meta, overwrite=overwrite) as writer:
        finished = {} if overwrite else dict(writer.finished_sources())
        todo = [t for t in index.tiles if finished.get(t.source) != "done"]
        summary.skipped = [t.source for t in index.tiles if finished.get(t.source) == "done"]
        if not todo:
            summary.already_complete = True
            summary.elapsed_s = time.perf_counter() - t0
            log.info("%s: already complete", output)
            return summary
        if summary.skipped:
            log.info("%s: resuming, %d of %d tile(s) already done", output,
                     len(summary.skipped), len(index))
        bad = [t for t in todo if not t.ok]
        # the largest tiles first, so that the last ones to finish are small and no
        # worker waits long on another at the end (longest processing time first)
        good = [t.path for t in sorted(todo, key=lambda t: -t.n_points) if t.ok]
        bar = _progress(len(todo), sum(t.n_points for t in todo), progress)
        try:
            def results():
                for t in bad:
                    yield failed_result(t, t.error or f"{t.path}: unreadable")
                if not good:
                    return
                if scheduler is not None:
                    yield from iter_dask(good, index, options, scheduler)
                else:
                    n_started, started = pool
                    if started is not None:
                        yield from iter_pool(good, index, options, n_started, pool=started)
                    else:
                        n = min(workers or os.cpu_count() or 1, len(good))
                        yield from iter_pool(good, index, options, n)

            for result in results():
                writer.write_tile(result)
                summary.add(result)
                if on_result is not None:
                    on_result(result)
                _advance(bar, result, summary, t0, len(todo))
        finally:
            if bar is not None:
                bar.close()
    summary.elapsed_s = time.perf_counter() - t0
    return summary


def _progress(n_tiles: int, n_points: int, enabled: bool):
    if not enabled:
        return None
    from tqdm.auto import tqdm

    return tqdm(total=n_tiles, desc="assess", unit="tile")


def _advance(bar, result, summary: RunSummary, t0: float, n_todo: int = 0) -> None:
    n_done = len(summary.done) + len(summary.failed)
    log.info("tile %d/%d %s: %s, %d ramp(s)", n_done, n_todo or n_done, result.source,
             result.status, len(result.ramps))
    if bar is None:
        return
    dt = max(time.perf_counter() - t0, 1e-9)
    bar.set_postfix(ramps=sum(summary.ramps.values()), failed=len(summary.failed),
                    pts_s=f"{summary.n_points / dt:,.0f}", refresh=False)
    bar.update(1)
