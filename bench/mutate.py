"""Mutation testing of the core modules with mutmut: kill rate per module, survivors listed.

Each module is mutated in a throw-away copy of the project (the working tree is never
touched), and each mutant is run against that module's own tests. A mutant *survives*
when every selected test still passes: either the tests are blind to that change, or the
change is equivalent (it cannot alter behaviour). Equivalent mutants are excused one by
one in ``bench/mutation_equivalents/<module>.toml`` with a reason; an excuse is pinned to the hash
of the function it sits in, so it lapses (and is reported) when that function changes.

Not part of CI (minutes per module). Run it before a release and whenever one of the
modules below changes::

    .venv/bin/python bench/mutate.py                     # every core module
    .venv/bin/python bench/mutate.py qc sblf --diffs     # two modules, show survivors' diffs

The kill rate is ``killed / (mutants - excused)``; timeouts count as killed (the mutant
made the tests hang, which a run would notice).
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import subprocess
import sys
import tempfile
import time
import tomllib
from dataclasses import dataclass, field
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
EXCUSES = ROOT / "bench" / "mutation_equivalents"

#: module key -> (source file, pytest selection)
MODULES: dict[str, tuple[str, list[str]]] = {
    "qc": ("rampgis/geometry/qc.py", ["tests/geometry/test_qc.py"]),
    "sblf": ("rampgis/geometry/sblf.py", ["tests/geometry/test_sblf.py"]),
    "lines": ("rampgis/measure/lines.py", ["tests/measure/test_lines.py",
                                          "tests/measure/test_lines_se.py"]),
    "segments": ("rampgis/measure/segments.py", ["tests/measure/test_segments.py"]),
    "image": ("rampgis/segment/image.py", ["tests/segment/test_image.py"]),
    "rules": ("rampgis/rules/__init__.py", ["tests/rules/test_rules.py",
                                           "tests/rules/test_standard_errors.py"]),
    "units": ("rampgis/units.py", ["tests/test_units.py"]),
    "ground": ("rampgis/bev/ground.py", ["tests/bev/test_ground.py",
                                        "tests/bev/test_ground_minima.py",
                                        "tests/bev/test_ground_exact.py"]),
    "render": ("rampgis/bev/render.py", ["tests/bev/test_render.py",
                                        "tests/bev/test_render_exact.py"]),
}

KILLED = {"killed", "timeout", "caught by type check", "segfault"}


@dataclass
class ModuleResult:
    key: str
    total: int = 0
    killed: int = 0
    excused: list[str] = field(default_factory=list)
    survived: list[str] = field(default_factory=list)
    other: dict[str, int] = field(default_factory=dict)
    stale_excuses: list[str] = field(default_factory=list)
    #: mutants stopped by mutmut's CPU limit (counted killed: an endless loop is a kill)
    timeouts: list[str] = field(default_factory=list)
    elapsed_s: float = 0.0

    @property
    def kill_rate(self) -> float:
        denom = self.total - len(self.excused)
        return self.killed / denom if denom else 1.0


def load_excuses(folder: Path = EXCUSES) -> dict[str, dict]:
    """``{mutant name: {"mutant", "function_hash", "reason"}}`` from the equivalents files.

    Each file holds ``[[equivalent]]`` tables; an entry without a reason is refused.
    """
    out: dict[str, dict] = {}
    for path in sorted(folder.glob("*.toml")):
        for entry in tomllib.loads(path.read_text()).get("equivalent", []):
            if not str(entry.get("reason", "")).strip():
                raise ValueError(f"{path}: excuse for {entry.get('mutant')} has no reason")
            out[entry["mutant"]] = entry
    return out


def _copy_project(dest: Path) -> None:
    for name in ("rampgis", "tests"):
        shutil.copytree(ROOT / name, dest / name,
                        ignore=shutil.ignore_patterns("__pycache__", "*.pyc"))
    text = (ROOT / "pyproject.toml").read_text()
    (dest / "pyproject.toml").write_text(text)


def _configure(dest: Path, source: str, selection: list[str]) -> None:
    config = (
        "\n[tool.mutmut]\n"
        'source_paths = ["rampgis/"]\n'
        f'only_mutate = ["{source}"]\n'
        f"pytest_add_cli_args_test_selection = {json.dumps(selection)}\n"
        'pytest_add_cli_args = ["-p", "no:cacheprovider", "-q", "-x"]\n'
        # CPU-time limit (estimate + constant) * 15 * 2: a test's share of a module-scoped
        # fixture is booked on whichever test ran first, so a mutant running other tests
        # could pass the estimate and be counted a timeout ("killed") without failing;
        # 5 s of slack keeps equivalent mutants survivors and still stops endless loops
        "timeout_constant = 5.0\n"
    )
    with open(dest / "pyproject.toml", "a") as fh:
        fh.write(config)


def _mutmut() -> str:
    exe = Path(sys.executable).with_name("mutmut")
    if not exe.exists():
        sys.exit("mutmut is not installed: .venv/bin/pip install -e '.[mutate]'")
    return str(exe)


def run_module(key: str, *, max_children: int, workdir: Path | None, diffs: bool,
               excuses: dict[str, dict], tests: list[str] | None = None,
               ) -> tuple[ModuleResult, dict[str, str]]:
    """Mutate one module in a fresh copy and classify every mutant."""
    from mutmut.stats import status_by_exit_code

    source, selection = MODULES[key]
    selection = tests or selection
    result = ModuleResult(key)
    base = Path(tempfile.mkdtemp(prefix=f"rampgis-mutate-{key}-", dir=workdir))
    _copy_project(base)
    _configure(base, source, selection)
    env = dict(os.environ)
    try:
        from rampgis.evaluate.splits import default_real_dir
        env.setdefault("RAMPGIS_REAL_DATA", str(default_real_dir()))
    except ImportError:
        pass
    t0 = time.perf_counter()
    proc = subprocess.run([_mutmut(), "run", "--max-children", str(max_children)],
                          cwd=base, env=env, capture_output=True, text=True)
    result.elapsed_s = time.perf_counter() - t0
    meta_path = base / "mutants" / (source + ".meta")
    if not meta_path.exists():
        tail = (proc.stdout + proc.stderr)[-3000:]
        raise RuntimeError(f"mutmut produced no results for {source}:\n{tail}")
    meta = json.loads(meta_path.read_text())
    hashes = meta.get("hash_by_function_name", {})
    shown: dict[str, str] = {}
    for name, code in sorted(meta["exit_code_by_key"].items()):
        status = status_by_exit_code[code]
        result.total += 1
        function = name.partition("__mutmut_")[0].rpartition(".")[2]
        excuse = excuses.get(name)
        if status == "timeout" and excuse \
                and excuse.get("function_hash") == hashes.get(function):
            # an equivalent mutant that ran out of CPU time did not fail a test
            result.excused.append(name)
            result.timeouts.append(name)
        elif status in KILLED:
            result.killed += 1
            if status == "timeout":
                result.timeouts.append(name)
            if excuse:
                result.stale_excuses.append(f"{name} (now killed)")
        elif status == "survived" and excuse:
            if excuse.get("function_hash") == hashes.get(function):
                result.excused.append(name)
            else:
                result.stale_excuses.append(f"{name} (function changed)")
                result.survived.append(name)
        elif status == "survived":
            result.survived.append(name)
        else:
            result.other[status] = result.other.get(status, 0) + 1
    if diffs:
        for name in result.survived:
            out = subprocess.run([_mutmut(), "show", name], cwd=base, env=env,
                                 capture_output=True, text=True)
            shown[name] = out.stdout.strip()
    for name in result.survived:
        function = name.partition("__mutmut_")[0].rpartition(".")[2]
        shown.setdefault(name + "#hash", hashes.get(function, ""))
    if workdir is None:
        shutil.rmtree(base, ignore_errors=True)
    return result, shown


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("modules", nargs="*", default=[], metavar="MODULE",
                    help=f"modules to mutate (default: all of {', '.join(MODULES)})")
    ap.add_argument("--max-children", type=int, default=os.cpu_count() or 1,
                    help="parallel mutant runs (default: all cores)")
    ap.add_argument("--diffs", action="store_true", help="print each survivor's diff")
    ap.add_argument("--keep", type=Path, default=None,
                    help="keep the mutated copies under this folder (to inspect with mutmut)")
    ap.add_argument("--tests", nargs="+", default=None,
                    help="pytest selection to use instead of the module's own tests")
    ap.add_argument("--json", type=Path, default=None, help="also write the results here")
    ap.add_argument("--min-kill-rate", type=float, default=0.85,
                    help="exit 1 when a module falls below this (default 0.85)")
    args = ap.parse_args(argv)
    unknown = sorted(set(args.modules) - set(MODULES))
    if unknown:
        ap.error(f"unknown module(s) {', '.join(unknown)}; choose from {', '.join(MODULES)}")
    keys = args.modules or list(MODULES)
    excuses = load_excuses()
    if args.keep:
        args.keep.mkdir(parents=True, exist_ok=True)
    rows = []
    worst = 1.0
    for key in keys:
        res, shown = run_module(key, max_children=args.max_children, workdir=args.keep,
                                diffs=args.diffs, excuses=excuses, tests=args.tests)
        worst = min(worst, res.kill_rate)
        rows.append(res)
        print(f"\n== {key} ({MODULES[key][0]}): {res.killed}/{res.total - len(res.excused)} "
              f"killed = {100 * res.kill_rate:.1f} %, {len(res.excused)} excused, "
              f"{len(res.survived)} survived, {res.elapsed_s:.0f} s", flush=True)
        for name in res.survived:
            print(f"  survived {name}  [function hash {shown.get(name + '#hash', '')}]")
            if args.diffs and shown.get(name):
                print("    " + shown[name].replace("\n", "\n    "))
        for stale in res.stale_excuses:
            print(f"  stale excuse {stale}")
        if res.timeouts:
            print(f"  stopped by the CPU limit: {len(res.timeouts)} "
                  f"({sum(n in res.excused for n in res.timeouts)} of them excused)")
        for status, n in res.other.items():
            print(f"  {status}: {n}")
    print("\n| module | mutants | killed | excused | survived | kill rate | time |")
    print("|---|---|---|---|---|---|---|")
    for r in rows:
        print(f"| {r.key} | {r.total} | {r.killed} | {len(r.excused)} | {len(r.survived)} "
              f"| {100 * r.kill_rate:.1f} % | {r.elapsed_s:.0f} s |")
    if args.json:
        args.json.write_text(json.dumps([r.__dict__ | {"kill_rate": r.kill_rate} for r in rows],
                                        indent=2))
    return 0 if worst >= args.min_kill_rate else 1


if __name__ == "__main__":
    raise SystemExit(main())
