"""CLI start-up (issue 17): `occplan --help` and `occplan validate ROOM` as whole processes.

Each command runs as `python -m occplan ...` in a scratch directory with PYTHONPATH set to a source
tree, so that this tree and (with --baseline REV) the tree of an older commit (`git archive`) run
side by side in one call. Rows run in turn, round by round, so that they share the machine's load;
per row: median wall and CPU (user + sys, from the children's rusage) seconds, and the median ratio of
its wall time to `python -c pass` in the same round. Bytecode is cached as in an installed package
(a scratch PYTHONPYCACHEPREFIX); where the environment sets PYTHONDONTWRITEBYTECODE (this one does),
two more rows run this tree as the environment does, compiling occplan's sources at each start.
Beside them, floors: what typer imports to print help (typer.rich_utils loads rich.markdown with
markdown-it, and rich.traceback with pygments and attrs; occplan loads it with stand-ins for those
two, `occplan.cli.app.load_help_renderer`), what typer imports to run a
command with its own coercion (typer 0.29 coerces every parameter through a pydantic TypeAdapter;
occplan's `PlainText` coerces text, paths and flags without), the room loader's numpy and shapely,
and what `validate` cannot go below: python, typer, rich's console and numpy + shapely. The last
column names the heavy packages each command imported (`python -X importtime`).

    python benchmarks/bench_cli_startup.py [--rounds 7] [--baseline f38d54f]
"""

from __future__ import annotations

import argparse
import os
import resource
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
ROOM = str(ROOT / "rooms" / "paper-sim.toml")
HEAVY = (
    "numba",
    "matplotlib",
    "dask",
    "distributed",
    "cvxpy",
    "scipy",
    "trimesh",
    "ezdxf",
    "pydantic",
    "markdown_it",
    "pygments",
    "attr",
    "shapely",
    "numpy",
)
FLOORS = {
    "floor: python -c pass": "pass",
    "floor: typer + its help renderer": "import typer, typer.rich_utils",
    "floor: typer's parameter coercion (pydantic)": "import typer, typer._adapters",
    "floor: numpy + shapely (the room loader's)": "import numpy, shapely",
    "floor: typer + rich console + numpy + shapely": "import typer, rich.console, numpy, shapely",
}


def _cpu() -> float:
    r = resource.getrusage(resource.RUSAGE_CHILDREN)
    return r.ru_utime + r.ru_stime


def _run(argv: list[str], env: dict[str, str], cwd: str) -> tuple[float, float, str]:
    c0, t0 = _cpu(), time.perf_counter()
    p = subprocess.run(argv, env=env, cwd=cwd, capture_output=True, text=True)
    wall, cpu = time.perf_counter() - t0, _cpu() - c0
    if p.returncode != 0:
        raise SystemExit(f"{' '.join(argv)} exited {p.returncode}: {p.stderr[-500:]}")
    return wall, cpu, p.stderr


def heavy_imported(importtime_stderr: str) -> list[str]:
    """Top-level packages of HEAVY named in `python -X importtime` output."""
    names = {line.rsplit("|", 1)[-1].strip() for line in importtime_stderr.splitlines()}
    return [h for h in HEAVY if any(n == h or n.startswith(h + ".") for n in names)]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rounds", type=int, default=7)
    ap.add_argument("--baseline", help="a git revision to run beside this tree")
    args = ap.parse_args()
    py = sys.executable
    scratch = tempfile.mkdtemp(prefix="occplan-cli-bench-")
    try:
        _bench(args, py, scratch)
    finally:
        shutil.rmtree(scratch, ignore_errors=True)


def _bench(args: argparse.Namespace, py: str, scratch: str) -> None:
    trees = {"this tree": str(ROOT)}
    if args.baseline:
        base = str(Path(scratch) / "baseline")
        os.mkdir(base)
        archive = subprocess.run(
            ["git", "-C", str(ROOT), "archive", args.baseline, "occplan"],
            capture_output=True,
            check=True,
        ).stdout
        subprocess.run(["tar", "-x", "-C", base], input=archive, check=True)
        trees = {args.baseline: base, **trees}
    # What an installed user runs: compiled bytecode cached (written by the warm-up round to a
    # scratch prefix, not beside the sources). This environment sets PYTHONDONTWRITEBYTECODE, so
    # an editable checkout compiles occplan's sources at every start: the last rows show that.
    as_is = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}
    cached = {k: v for k, v in as_is.items() if k != "PYTHONDONTWRITEBYTECODE"}
    cached["PYTHONPYCACHEPREFIX"] = str(Path(scratch) / "pyc")
    rows: dict[str, tuple[list[str], dict[str, str]]] = {
        label: ([py, "-c", code], cached) for label, code in FLOORS.items()
    }
    runs = [(name, tree, cached) for name, tree in trees.items()]
    if "PYTHONDONTWRITEBYTECODE" in as_is:
        runs.append(("this tree, no .pyc", str(ROOT), as_is))
    for name, tree, env0 in runs:
        env = {**env0, "PYTHONPATH": tree}
        rows[f"occplan --help ({name})"] = ([py, "-m", "occplan", "--help"], env)
        rows[f"occplan validate ROOM ({name})"] = ([py, "-m", "occplan", "validate", ROOM], env)
    times: dict[str, list[tuple[float, float]]] = {label: [] for label in rows}
    for _ in range(args.rounds + 1):  # the first round warms the caches and is not counted
        for label, (argv, env) in rows.items():
            times[label].append(_run(argv, env, scratch)[:2])
    heavy = {
        label: heavy_imported(_run([argv[0], "-X", "importtime", *argv[1:]], env, scratch)[2])
        for label, (argv, env) in rows.items()
    }
    width = max(map(len, rows))
    print(f"{args.rounds} rounds; ROOM = rooms/paper-sim.toml; {os.cpu_count()} CPUs, shared")
    print(f"{'command':<{width}}  wall s  cpu s  wall / python -c pass  heavy packages imported")
    ref = [w for w, _ in times["floor: python -c pass"][1:]]
    for label, ts in times.items():
        wall = [w for w, _ in ts[1:]]
        cpu = [c for _, c in ts[1:]]
        ratio = statistics.median(w / r for w, r in zip(wall, ref, strict=True))
        print(
            f"{label:<{width}}  {statistics.median(wall):6.3f}  {statistics.median(cpu):5.3f}"
            f"  {ratio:21.1f}  {', '.join(heavy[label]) or '-'}"
        )


if __name__ == "__main__":
    main()
