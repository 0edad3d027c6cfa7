"""Cost of the compiled symbolic-dynamics kernel: build once, then Functions per robot.

Prints
- the kernel's build time and compile memory: with ``--rebuild`` the kernel is compiled
  afresh into a temporary cache directory and measured here (peak of the summed resident
  memory of all compiler processes running at once, sampled every 0.1 s, and the largest
  single compiler process from ``getrusage(RUSAGE_CHILDREN)``); without it, the build time
  recorded in the cache entry's manifest;
- the time to generate the Functions of two_link, ur5 and panda (run the kernel on the
  model and deserialize its output; best of 5), and of a cached ``symbolic_dynamics`` call;
- the SX instruction count of every Function (``casadi.Function.n_instructions``);
- with ``--units VARIANT`` instead: where a cold build's time and memory go, per
  translation unit. The kernel's sources are compiled afresh in a temporary folder with the
  flags of :mod:`fbl_pin.symbolic.kernel_build` (two compilers at once, heaviest first, as
  the build does), each compiler process measured by ``os.wait4``: CPU seconds (user +
  system, which other load on the machine does not inflate), wall seconds and peak
  resident memory; then the link. Build-system variants (no source is changed):
  ``baseline``; ``pch`` (``kernel.hpp`` -- Pinocchio's ``autodiff/casadi.hpp`` and
  ``multibody.hpp`` -- precompiled once, then used by every unit); ``time-report``
  (baseline with GCC's ``-ftime-report``: parse / template instantiation / code generation
  per unit, written beside the table); ``low-memory`` (GCC's garbage collector run sooner,
  ``--param ggc-min-expand=10 --param ggc-min-heapsize=65536``). Each variant is one cold
  build (6 CPU minutes on a quiet machine); ``--only UNIT ...`` compiles some units only;
- with ``--compare-with EXECUTABLE``: the largest difference between every Function of the
  kernel built from these sources and those of another kernel executable (an older
  build, say), on two_link, UR5, Panda, kinova and a chain of the twelve joint types of
  the kernel's arm joint collection, at seeded random states, with their SX instruction
  counts.

Usage: python benchmarks/bench_kernel.py [--rebuild | --units VARIANT [--only UNIT ...]
       | --compare-with EXECUTABLE]
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

import example_robot_data as erd
import numpy as np
import pinocchio as pin

from fbl_pin.symbolic import (
    FUNCTION_NAMES,
    build_kernel,
    dynamic_parameters,
    kernel_build,
    run_kernel,
    symbolic_dynamics,
)

TWO_LINK_URDF = Path(__file__).resolve().parents[1] / "urdf" / "two_link.urdf"


def _rss_of_processes_mentioning(text: str) -> int:
    """Summed resident memory [bytes] of live processes whose command line contains text."""
    total = 0
    for proc in Path("/proc").iterdir():
        if not proc.name.isdigit():
            continue
        try:
            if text not in (proc / "cmdline").read_bytes().decode(errors="replace"):
                continue
            for line in (proc / "status").read_text().splitlines():
                if line.startswith("VmRSS:"):
                    total += int(line.split()[1]) * 1024
        except OSError:
            continue
    return total


def rebuild(cache_dir: Path | None = None) -> None:
    """Build the kernel afresh into a temporary folder (or ``cache_dir``, kept) and measure."""
    with tempfile.TemporaryDirectory(prefix="fbl_pin_bench_kernel_") as scratch:
        tmp = str(cache_dir) if cache_dir is not None else scratch
        peak = 0
        done = threading.Event()

        def sample() -> None:
            nonlocal peak
            while not done.is_set():
                peak = max(peak, _rss_of_processes_mentioning(tmp))
                time.sleep(0.1)

        sampler = threading.Thread(target=sample, daemon=True)
        sampler.start()
        start = time.perf_counter()
        executable = build_kernel(force=True, cache_dir=Path(tmp))
        wall = time.perf_counter() - start
        done.set()
        sampler.join()
        largest = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss * 1024
        manifest = json.loads((executable.parent / "manifest.json").read_text())
    print(f"kernel build (fresh, --rebuild): {wall:.1f} s wall, into {executable.parent}")
    print(f"  load average after: {' '.join(f'{x:.1f}' for x in os.getloadavg())}")
    print(f"  peak summed RSS of concurrent compiler processes: {peak / 1e9:.2f} GB")
    print(f"  largest single compiler process (ru_maxrss):      {largest / 1e9:.2f} GB")
    _print_units(manifest)


def _print_units(manifest: dict) -> None:
    print(f"  flags: {' '.join(manifest['flags'])}")
    cpu = manifest.get("unit_cpu_seconds", {})
    rss = manifest.get("unit_peak_rss_mb", {})
    for unit, seconds in manifest["unit_seconds"].items():
        extra = f"  cpu {cpu[unit]:7.1f} s  peak {rss[unit] / 1e3:5.2f} GB" if unit in cpu else ""
        print(f"  {unit:<16} {seconds:7.1f} s wall{extra}")
    if cpu:
        print(f"  {'all units':<16} {sum(cpu.values()):7.1f} s CPU")


def cached_build() -> None:
    start = time.perf_counter()
    executable = build_kernel()
    lookup = time.perf_counter() - start
    manifest = json.loads((executable.parent / "manifest.json").read_text())
    print(
        f"kernel build (recorded in {executable.parent.name}/manifest.json): "
        f"{manifest['build_seconds']:.1f} s wall; peak RAM: run with --rebuild"
    )
    _print_units(manifest)
    print(f"  cache lookup now: {lookup * 1e3:.1f} ms")


def models() -> dict[str, pin.Model]:
    return {
        "two_link": pin.buildModelFromUrdf(str(TWO_LINK_URDF)),
        "ur5": erd.load("ur5").model,
        "panda": erd.load("panda").model,
    }


def generation() -> None:
    executable = build_kernel()
    print("\nFunction generation per robot (kernel run + deserialize, best of 5):")
    header = "robot      nq  generate   cached " + " ".join(f"{n:>14}" for n in FUNCTION_NAMES)
    print(header)
    for name, model in models().items():
        times = []
        for _ in range(5):
            start = time.perf_counter()
            functions = run_kernel(model, executable)
            times.append(time.perf_counter() - start)
        symbolic_dynamics(model)
        start = time.perf_counter()
        symbolic_dynamics(model)
        cached = time.perf_counter() - start
        counts = " ".join(f"{functions[n].n_instructions():>14d}" for n in FUNCTION_NAMES)
        print(
            f"{name:<10} {model.nq:>2} {min(times) * 1e3:7.1f} ms {cached * 1e3:6.2f} ms {counts}"
        )
    print("(columns after 'cached': SX instruction counts)")


class _Measured:
    """One compiler process and, once reaped, its CPU seconds, wall seconds and peak RSS."""

    def __init__(self, name: str, argv: list[str], log: Path) -> None:
        self.name = name
        self.argv = argv
        self.log = log
        with log.open("wb") as stream:
            self.process = subprocess.Popen(argv, stdout=stream, stderr=subprocess.STDOUT)
        self.start = time.monotonic()
        self.wall = self.cpu = 0.0
        self.peak_bytes = 0
        self.status: int | None = None

    def poll(self) -> bool:
        """Reap the process if it ended (``os.wait4``: its own rusage); True when done."""
        pid, status, usage = os.wait4(self.process.pid, os.WNOHANG)
        if pid == 0:
            return False
        self.wall = time.monotonic() - self.start
        self.cpu = usage.ru_utime + usage.ru_stime
        self.peak_bytes = usage.ru_maxrss * 1024  # kilobytes on Linux
        self.status = os.waitstatus_to_exitcode(status)
        self.process.returncode = self.status
        if self.status != 0:
            sys.exit(f"{self.name} failed ({self.status}):\n{self.log.read_text()[-4000:]}")
        return True


def _run_all(jobs: list[tuple[str, list[str], Path]], parallel: int) -> list[_Measured]:
    pending, running, done = list(jobs), [], []
    while pending or running:
        while pending and len(running) < parallel:
            running.append(_Measured(*pending.pop(0)))
        time.sleep(0.05)
        for item in list(running):
            if item.poll():
                running.remove(item)
                done.append(item)
                print(
                    f"  {item.name:<16} cpu {item.cpu:6.1f} s  wall {item.wall:6.1f} s  "
                    f"peak {item.peak_bytes / 1e9:5.2f} GB",
                    flush=True,
                )
    return done


def units(variant: str, only: list[str] | None = None) -> None:
    """Compile the kernel's units afresh with one build-system variant; print the table.

    ``only`` restricts the build to some units (no link then): a variant's effect on one
    unit costs a fraction of a cold build.
    """
    toolchain = kernel_build.find_toolchain()
    command = kernel_build._compiler_command(None)
    flags = [
        *kernel_build._CXXFLAGS,
        *(f"-D{define}" for define in kernel_build._DEFINES),
        *(f"-I{path}" for path in toolchain.include_dirs),
    ]
    if variant == "time-report":
        flags.append("-ftime-report")
    if variant == "low-memory":  # GCC collects its garbage sooner: less RAM, more CPU
        flags += ["--param", "ggc-min-expand=10", "--param", "ggc-min-heapsize=65536"]
    parallel = kernel_build._parallel_jobs(len(kernel_build._UNITS))
    sources = kernel_build._read_sources()
    selected = [unit for unit in kernel_build._UNITS if not only or unit in only]
    with tempfile.TemporaryDirectory(prefix="fbl_pin_bench_units_") as tmp:
        build = Path(tmp)
        for name, text in sources.items():
            (build / name).write_bytes(text)
        print(f"variant {variant}: {shlex_join([*command, *kernel_build._CXXFLAGS])}")
        print(f"  {parallel} compilers at once; loadavg before {os.getloadavg()[0]:.2f}")
        start = time.monotonic()
        measured: list[_Measured] = []
        if variant == "pch":
            header = build / kernel_build._HEADER
            measured += _run_all(
                [
                    (
                        "kernel.hpp.gch",
                        [*command, *flags, "-x", "c++-header", str(header), "-o", f"{header}.gch"],
                        build / "pch.log",
                    )
                ],
                1,
            )
            flags.append("-Winvalid-pch")  # a precompiled header that does not fit is an error
        measured += _run_all(
            [
                (
                    unit,
                    [*command, *flags, "-c", str(build / unit), "-o", str(build / f"{unit}.o")],
                    build / f"{unit}.log",
                )
                for unit in selected
            ],
            parallel,
        )
        if only:
            wall = time.monotonic() - start
            _print_table(measured, {}, wall)
            return
        link = [
            *command,
            "-pthread",
            *kernel_build._LDFLAGS,
            "-o",
            str(build / "fbl_pin_kernel"),
            *(str(build / f"{unit}.o") for unit in kernel_build._UNITS),
            *(f"-L{path}" for path in toolchain.library_dirs),
            *(f"-Wl,-rpath,{path}" for path in toolchain.library_dirs),
            *(f"-l{lib}" for lib in kernel_build._LIBS),
        ]
        measured += _run_all([("link", link, build / "link.log")], 1)
        wall = time.monotonic() - start
        objects = {unit: (build / f"{unit}.o").stat().st_size for unit in kernel_build._UNITS}
        size = (build / "fbl_pin_kernel").stat().st_size
        if variant == "time-report":
            reports = Path(tempfile.gettempdir()) / "fbl_pin_kernel_time_report"
            reports.mkdir(exist_ok=True)
            for unit in kernel_build._UNITS:
                (reports / f"{unit}.txt").write_text((build / f"{unit}.log").read_text())
            print(f"  -ftime-report output per unit in {reports}")
        version = subprocess.run(
            [str(build / "fbl_pin_kernel"), "--version"], capture_output=True, text=True
        )
    _print_table(measured, {**objects, "link": size}, wall)
    print(f"kernel --version: {version.stdout.strip()}")


def _print_table(measured: list[_Measured], sizes: dict[str, int], wall: float) -> None:
    total_cpu = sum(item.cpu for item in measured)
    print("\n| unit | CPU s | wall s | peak RSS GB | object MB |\n|---|---:|---:|---:|---:|")
    for item in measured:
        print(
            f"| {item.name} | {item.cpu:.1f} | {item.wall:.1f} | {item.peak_bytes / 1e9:.2f} "
            f"| {sizes.get(item.name, 0) / 1e6:.1f} |"
        )
    print(
        f"| **all** | **{total_cpu:.1f}** | **{wall:.1f}** (build) | "
        f"{max(item.peak_bytes for item in measured) / 1e9:.2f} (largest) | |"
    )
    print(f"ideal wall on 2 cores (CPU / 2): {total_cpu / 2:.1f} s")


def shlex_join(words: list[str]) -> str:
    import shlex

    return shlex.join(words)


def every_arm_joint() -> pin.Model:
    """The test suite's chain of the twelve joint types of the arm collection."""
    urdf = Path(__file__).resolve().parents[1] / "tests" / "data" / "every_arm_joint.urdf"
    return pin.buildModelFromUrdf(str(urdf))


def compare_with(other: Path, states: int = 50) -> None:
    """Largest difference between this kernel's Functions and ``other``'s, per robot."""
    robots = {**models(), "kinova": erd.load("kinova").model, "every_arm_joint": every_arm_joint()}
    print(f"this kernel: {build_kernel()}\nother kernel: {other}")
    print(f"max |this - other| over {states} seeded random states, every output entry:")
    print(f"{'robot':<16} " + " ".join(f"{name:>15}" for name in FUNCTION_NAMES))
    for name, model in robots.items():
        mine, theirs = run_kernel(model), run_kernel(model, Path(other))
        params = dynamic_parameters(model)
        rng = np.random.default_rng(0)
        worst = dict.fromkeys(FUNCTION_NAMES, 0.0)
        for _ in range(states):
            # Seeded: q = neutral (+) a random displacement (a continuous joint's cos, sin).
            q = pin.integrate(model, pin.neutral(model), rng.uniform(-np.pi, np.pi, model.nv))
            v, a, tau = (rng.uniform(-5.0, 5.0, model.nv) for _ in range(3))
            arguments = {
                "rnea": (q, v, a, params),
                "nle": (q, v, params),
                "gravity": (q, params),
                "crba": (q, params),
                "aba": (q, v, tau, params),
                "minv": (q, params),
                "frame_position": (q,),
                "frame_placement": (q, a),
            }
            for function, args in arguments.items():
                for ours, others in zip(
                    mine[function].call(list(args)),
                    theirs[function].call(list(args)),
                    strict=True,
                ):
                    difference = float(np.max(np.abs(np.asarray(ours) - np.asarray(others))))
                    worst[function] = max(worst[function], difference)
        timings: dict[Path, list[float]] = {build_kernel(): [], Path(other): []}
        for _ in range(5):  # interleaved: both kernels see the same load
            for executable, times in timings.items():
                start = time.perf_counter()
                run_kernel(model, executable)
                times.append(time.perf_counter() - start)
        mine_ms, theirs_ms = (min(times) * 1e3 for times in timings.values())
        print(f"{name:<16} " + " ".join(f"{worst[f]:>15.1e}" for f in FUNCTION_NAMES))
        print(f"{'  generate':<16} this {mine_ms:.1f} ms, other {theirs_ms:.1f} ms (best of 5)")
        counts = [
            f"{mine[f].n_instructions()}/{theirs[f].n_instructions()}" for f in FUNCTION_NAMES
        ]
        print(f"{'  instructions':<16} " + " ".join(f"{c:>15}" for c in counts))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument(
        "--rebuild", action="store_true", help="compile the kernel afresh in a temporary cache"
    )
    parser.add_argument(
        "--cache-dir",
        type=Path,
        default=None,
        help="with --rebuild: build into this kernel cache folder and keep it",
    )
    parser.add_argument(
        "--only", nargs="+", default=None, help="with --units: compile only these units"
    )
    parser.add_argument(
        "--units",
        choices=["baseline", "pch", "time-report", "low-memory"],
        default=None,
        help="compile the kernel's units afresh with this variant; CPU, wall, RSS per unit",
    )
    parser.add_argument(
        "--compare-with",
        type=Path,
        default=None,
        metavar="EXECUTABLE",
        help="largest differences between this kernel's Functions and another kernel's",
    )
    args = parser.parse_args()
    if args.compare_with:
        compare_with(args.compare_with)
        return
    if args.units:
        units(args.units, args.only)
        return
    if args.rebuild:
        rebuild(args.cache_dir)
    else:
        cached_build()
    generation()


if __name__ == "__main__":
    main()
