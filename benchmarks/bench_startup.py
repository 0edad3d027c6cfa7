"""Start-up of ``fbl-pin simulate``: the whole process, warm caches, over several runs.

Each command runs as a new process (after one warm-up run that fills the caches: the
compiled kernel, the compiled loop, Python's bytecode), ``--runs`` times, the variants in
turn (A B A B ...) so that a drift of the shared machine hits all alike. Reported per
command: wall seconds (what a user waits) and CPU seconds (user + system of the process
and its children, from ``getrusage``; other load inflates it far less), as minimum and
median, and the floor: the interpreter importing only numpy, Pinocchio and CasADi, which
every run needs.

With ``--against SRC`` the same commands also run with ``PYTHONPATH=SRC`` (another
checkout's ``src``, e.g. the main branch) and the ratios this/other are printed, pair by
pair (median of the ratios). ``--importtime`` prints the slowest imports of the default
run (``python -X importtime``, cumulative microseconds).

Usage: python benchmarks/bench_startup.py [--runs 7] [--against /work/main/src] [--importtime]
"""

from __future__ import annotations

import argparse
import os
import resource
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

SOURCE = Path(__file__).resolve().parents[1] / "src"

COMMANDS: dict[str, list[str]] = {
    "floor: import numpy, pinocchio, casadi": ["-c", "import numpy, pinocchio, casadi"],
    "import fbl_pin": ["-c", "import fbl_pin"],
    "fbl-pin simulate": ["-m", "fbl_pin.cli", "simulate"],
    "fbl-pin simulate --engine compiled": ["-m", "fbl_pin.cli", "simulate", "--engine", "compiled"],
}


#: Where the runs keep their bytecode (warm after the warm-up run), so that no checkout's
#: source folder is written to.
PYCACHE = Path(tempfile.gettempdir()) / "fbl_pin_bench_startup_pycache"


def _environment(source: Path) -> dict[str, str]:
    env = {key: value for key, value in os.environ.items() if key != "PYTHONDONTWRITEBYTECODE"}
    env["PYTHONPATH"] = str(source)
    env["PYTHONPYCACHEPREFIX"] = str(PYCACHE)
    return env


def run_once(arguments: list[str], env: dict[str, str]) -> tuple[float, float]:
    """Wall and CPU seconds of one process running ``python *arguments``."""
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    start = time.perf_counter()
    result = subprocess.run(
        [sys.executable, *arguments], env=env, capture_output=True, text=True, check=False
    )
    wall = time.perf_counter() - start
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    if result.returncode != 0:
        raise SystemExit(f"{arguments} failed:\n{result.stderr}")
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    return wall, cpu


def _summary(values: list[float]) -> str:
    return f"{min(values) * 1e3:7.0f} {statistics.median(values) * 1e3:7.0f}"


def measure(runs: int, sources: dict[str, Path]) -> None:
    environments = {label: _environment(source) for label, source in sources.items()}
    print(f"{runs} runs each after one warm-up; load average {os.getloadavg()[0]:.1f}")
    header = f"{'command':<40}{'variant':<8}  wall ms (min, median)  CPU ms (min, median)"
    print(header)
    for name, arguments in COMMANDS.items():
        walls: dict[str, list[float]] = {label: [] for label in sources}
        cpus: dict[str, list[float]] = {label: [] for label in sources}
        for env in environments.values():
            run_once(arguments, env)  # warm-up: caches and bytecode
        for _ in range(runs):
            for label, env in environments.items():
                wall, cpu = run_once(arguments, env)
                walls[label].append(wall)
                cpus[label].append(cpu)
        for label in sources:
            print(f"{name:<40}{label:<8}  {_summary(walls[label])}         {_summary(cpus[label])}")
        if len(sources) == 2:
            this, other = sources
            wall_ratio = statistics.median(
                a / b for a, b in zip(walls[this], walls[other], strict=True)
            )
            cpu_ratio = statistics.median(
                a / b for a, b in zip(cpus[this], cpus[other], strict=True)
            )
            print(
                f"{'':<40}{'ratio':<8}  {this}/{other}: wall {wall_ratio:.2f}, CPU {cpu_ratio:.2f}"
            )


def importtime(source: Path, top: int = 15) -> None:
    env = _environment(source)
    arguments = COMMANDS["fbl-pin simulate"]
    subprocess.run([sys.executable, *arguments], env=env, capture_output=True, check=True)
    result = subprocess.run(
        [sys.executable, "-X", "importtime", *arguments], env=env, capture_output=True, text=True
    )
    rows = []
    for line in result.stderr.splitlines():
        if not line.startswith("import time:") or "cumulative" in line:
            continue
        _, cumulative, name = line.removeprefix("import time:").split("|")
        depth = (len(name) - len(name.lstrip())) // 2
        if depth <= 1:  # top-level imports and their direct imports
            rows.append((int(cumulative), name.strip()))
    print(f"\nslowest imports of `fbl-pin simulate` (cumulative µs, {source}):")
    for cumulative, name in sorted(rows, reverse=True)[:top]:
        print(f"  {cumulative:>9} {name}")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=7, help="counted runs per command")
    parser.add_argument(
        "--against", type=Path, default=None, help="another checkout's src to compare with"
    )
    parser.add_argument("--importtime", action="store_true", help="print the slowest imports")
    args = parser.parse_args()
    sources = {"this": SOURCE}
    if args.against is not None:
        sources["other"] = args.against.resolve()
    measure(args.runs, sources)
    if args.importtime:
        importtime(SOURCE)


if __name__ == "__main__":
    main()
