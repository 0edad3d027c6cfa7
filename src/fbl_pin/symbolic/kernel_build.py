"""The compiled symbolic-dynamics kernel: find the toolchain, build it once per installation.

The PyPI ``pin`` wheel has no ``pinocchio.casadi`` module, but it ships Pinocchio's C++
headers, which can be instantiated on ``casadi::SX`` against the headers and library of
the ``casadi`` wheel. The C++ sources next to this module (``kernel.hpp`` and the
``*.cpp`` files) form a small, model-independent executable: it reads a Pinocchio model
written by ``pinocchio.Model.saveToBinary``, runs Pinocchio's RNEA, CRBA, ABA,
``computeMinverse`` and forward kinematics on SX with the inertial parameters as symbolic
inputs, and writes the resulting ``casadi.Function`` objects to a file.

The executable is compiled once per combination of sources, ``pin`` and ``casadi``
wheels and compiler (the cache key), never per robot, into
``$XDG_CACHE_HOME/fbl_pin/kernel/<key>/`` (default ``~/.cache/fbl_pin/kernel/<key>/``).
The wheels enter the key by their content (their ``RECORD``, the SHA-256 of every
installed file; Boost by its wheel's name, version and tags), not by where they are
installed: virtual environments with identical
wheels share one build, and the kernel is always run with the current environment's
library folders first on ``LD_LIBRARY_PATH`` (:func:`kernel_environment`; the executable
records its first environment as a ``RUNPATH``, which that variable overrides).
A file lock keeps parallel processes (pytest workers) from building it twice; the build
happens in a temporary directory that is renamed into place when complete, so a cache
entry is either whole or absent. The compiler is ``c++`` unless the conventional ``CXX``
environment variable or the ``compiler`` argument of :func:`build_kernel` names another
(split like a shell does, so ``CXX="ccache g++"`` works). The build and the run are for
Linux with the GNU toolchain (``RUNPATH`` via ``--enable-new-dtags``, ``LD_LIBRARY_PATH``);
other systems would need their own linker flags and library search variable.

Each entry's ``manifest.json`` records the compiler's identity and the executable's size
and SHA-256; an executable that does not match (truncated, overwritten) is rebuilt, never
run. Only building needs the compiler: when it cannot be run (not installed, not on
``PATH``), an entry built for the same sources and ``pin``/``casadi`` versions by any
compiler is found through the identities recorded in the manifests. A cache that cannot be
written raises :class:`~fbl_pin.exceptions.KernelError` naming the folder, and a build
stopped by ``SIGTERM`` removes its temporary folder.

Where ``import pinocchio.casadi`` works (a conda install), the same Functions could come
from it; fbl_pin does not use that path because PyPI users never have it.
"""

from __future__ import annotations

import functools
import hashlib
import os
import re
import shlex
import sys
import time
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

import casadi
import pinocchio

from ..exceptions import KernelError
from ..toolchain.cache import (
    XDG_REMEDY,
    cache_root,
    exclusive_lock,
    file_fingerprint,
    fingerprint_mismatch,
    read_manifest,
    terminate_cleanly,
    unwritable_message,
    write_manifest,
)

if TYPE_CHECKING:
    import subprocess

#: Versions of the wheels the kernel is developed and tested against (see pyproject).
SUPPORTED_VERSIONS: dict[str, str] = {"pin": "4.1.0", "casadi": "3.8.2"}

#: Names of the Functions the kernel writes, in the order it writes them.
FUNCTION_NAMES: tuple[str, ...] = (
    "rnea",
    "nle",
    "gravity",
    "crba",
    "aba",
    "minv",
    "frame_position",
    "frame_placement",
)

_HEADER = "kernel.hpp"
# Translation units in the order they start (measured with the arm joint collection at
# load 3.5, see benchmarks/README.md: kernel.cpp 31 CPU s, 1.8 GB peak RSS; aba 23 s,
# 1.3 GB; minv, crba, rnea, kinematics 18-20 s, 1.2-1.25 GB). The algorithm units first,
# heaviest first, and kernel.cpp, the largest in memory, last: its peak (at its end)
# then meets no other unit's. Started first, alongside aba.cpp, the two peaks met at
# 3.04 GB summed.
_UNITS: tuple[str, ...] = (
    "aba.cpp",
    "minv.cpp",
    "crba.cpp",
    "rnea.cpp",
    "kinematics.cpp",
    "kernel.cpp",
)
_EXECUTABLE = "fbl_pin_kernel"
_MANIFEST = "manifest.json"
# The state of the executable when its SHA-256 last matched the manifest.
_VERIFIED = "verified.json"

# The generator only builds expression graphs (tens of milliseconds per robot even
# unoptimised), so -O0 is chosen: it halves the compile time of -O1. Never -march=native
# (it crashes code that shares inline functions with libpinocchio).
_CXXFLAGS: tuple[str, ...] = ("-std=c++17", "-O0", "-pthread", "-Wno-deprecated-declarations")
# Pinocchio's exported INTERFACE_COMPILE_DEFINITIONS (cmeel.prefix/lib/cmake/pinocchio).
_DEFINES: tuple[str, ...] = (
    "BOOST_MPL_CFG_NO_PREPROCESSED_HEADERS",
    "BOOST_MPL_LIMIT_LIST_SIZE=30",
    "BOOST_MPL_LIMIT_VECTOR_SIZE=30",
    "BOOST_FUSION_INVOKE_MAX_ARITY=12",
    "PINOCCHIO_ENABLE_TEMPLATE_INSTANTIATION",
)
_LIBS: tuple[str, ...] = ("pinocchio_default", "boost_serialization", "casadi")
# The rpath as a RUNPATH, which LD_LIBRARY_PATH overrides (kernel_environment): a build
# shared by environments with identical wheels loads the running environment's libraries.
_LDFLAGS: tuple[str, ...] = ("-Wl,--enable-new-dtags",)

# Peak resident memory of one compiler process on the heaviest unit (measured: 1.9 GB,
# kernel.cpp, with the arm joint collection; 2.9 GB before it); the number of parallel
# jobs is limited so that they fit in the available memory.
_BYTES_PER_JOB = 2_200_000_000
_STDERR_TAIL = 8000


@dataclass(frozen=True)
class Toolchain:
    """Where the installed wheels keep what the kernel compiles and links against.

    Attributes
    ----------
    include_dirs : tuple of Path
        Header search paths (Pinocchio and Boost from ``cmeel.prefix``, casadi, Eigen).
    library_dirs : tuple of Path
        Library search paths, also written into the executable's rpath.
    pin_version, casadi_version : str
        Installed versions of the ``pin`` and ``casadi`` distributions.
    wheels_digest : str
        SHA-256 of the installed content of the distributions the kernel compiles and
        links against (:data:`KERNEL_DISTRIBUTIONS`, :data:`KERNEL_VERSIONED_DISTRIBUTIONS`);
        empty if one has no ``RECORD``, and then the cache key uses the folders instead.
    """

    include_dirs: tuple[Path, ...]
    library_dirs: tuple[Path, ...]
    pin_version: str
    casadi_version: str
    wheels_digest: str = ""


#: Distributions whose files the kernel compiles against or links with, identified by
#: their ``RECORD`` (every installed file with its SHA-256): Pinocchio's headers and
#: libraries, casadi's headers, Eigen and library.
KERNEL_DISTRIBUTIONS: tuple[str, ...] = ("libpinocchio", "casadi")
#: The same, identified by name, version and wheel tags only (``WHEEL``): Boost, whose
#: 2 MB ``RECORD`` would cost every process ~15 ms to hash. A PyPI wheel's file name
#: (name, version, tags) never stands for two different files.
KERNEL_VERSIONED_DISTRIBUTIONS: tuple[str, ...] = ("cmeel-boost",)
#: The metadata file read of each distribution for :func:`wheels_digest`, in that order.
_WHEEL_FILES: tuple[tuple[str, str], ...] = (
    *((name, "RECORD") for name in KERNEL_DISTRIBUTIONS),
    *((name, "WHEEL") for name in KERNEL_VERSIONED_DISTRIBUTIONS),
)


def wheels_digest(records: Sequence[tuple[str, bytes]]) -> str:
    """SHA-256 over the ``RECORD`` (or ``WHEEL``) files of some installed distributions.

    A ``RECORD`` names every installed file (relative to ``site-packages``) with its
    SHA-256 and size, so two environments whose digests agree hold the same files: they
    may share a kernel build. The file is hashed as it is: an installer that writes it
    differently (another ``INSTALLER`` line, another order) only costs a separate build,
    never a shared one between different wheels.

    Parameters
    ----------
    records : sequence of (str, bytes)
        ``(distribution name, bytes of its RECORD or WHEEL)``.

    Returns
    -------
    str
        Hexadecimal SHA-256.
    """
    digest = hashlib.sha256()
    for name, record in records:
        digest.update(name.encode() + b"\0" + hashlib.sha256(record).digest())
    return digest.hexdigest()


def _normalized(name: str) -> str:
    """A distribution's name as ``importlib.metadata`` compares it (PEP 503, underscores)."""
    return re.sub(r"[-_.]+", "_", name).lower()


def _dist_info_folders(names: Sequence[str]) -> dict[str, Path] | None:
    """The ``.dist-info`` folder of each distribution, found as ``importlib.metadata`` does.

    The first entry of ``sys.path`` holding a ``<name>-<version>.dist-info`` (or
    ``.egg-info``) folder of a distribution is the one installed. Listing the few folders of
    ``sys.path`` costs well under a millisecond; importing ``importlib.metadata`` (``email``,
    ``csv``, ``zipfile``) costs 20-45 ms, which every ``fbl-pin`` process would pay.

    Returns
    -------
    dict of str to Path or None
        The folder of each name; None when one is not found in a plain folder (an
        ``.egg-info``, an entry of ``sys.path`` that is an archive), so that the caller
        asks ``importlib.metadata`` itself.
    """
    wanted = {_normalized(name): name for name in names}
    found: dict[str, Path] = {}
    for entry in sys.path:
        folder = entry or "."
        try:
            children = os.listdir(folder)
        except OSError:
            if os.path.exists(folder):
                return None  # a zip archive (or unreadable): importlib.metadata reads those
            continue
        for child in children:
            stem, _, suffix = child.lower().rpartition(".")
            if suffix not in ("dist-info", "egg-info"):
                continue
            name = wanted.get(_normalized(stem.partition("-")[0]))
            if name is None or name in found:
                continue
            if suffix != "dist-info":
                return None
            found[name] = Path(folder, child)
        if len(found) == len(wanted):
            return found
    return None


def _metadata_version(folder: Path) -> str | None:
    """The ``Version`` field of a ``.dist-info`` folder's ``METADATA`` (its header part)."""
    try:
        text = (folder / "METADATA").read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError):
        return None
    for line in text.splitlines():
        if not line.strip():
            break  # the header ends at the first blank line; the description follows
        field, colon, value = line.partition(":")
        if colon and field.strip().lower() == "version":
            return value.strip()
    return None


@dataclass(frozen=True)
class _Wheels:
    """What the kernel's cache key takes from the installed wheels (:func:`find_toolchain`)."""

    pin_version: str
    casadi_version: str
    digest: str


def _wheels_from_folders() -> _Wheels | None:
    """:class:`_Wheels` read straight from the ``.dist-info`` folders; None if not found.

    Reads the same files as :func:`_wheels_from_metadata`, decoded the same way, so the
    digest (and the kernel's cache key) is the same as ``importlib.metadata`` gives.
    """
    folders = _dist_info_folders(["pin", "casadi", *(name for name, _ in _WHEEL_FILES)])
    if folders is None:
        return None
    versions = {name: _metadata_version(folder) for name, folder in folders.items()}
    if versions["pin"] is None or versions["casadi"] is None:
        return None
    records = []
    for name, file in _WHEEL_FILES:
        try:
            text = (folders[name] / file).read_text(encoding="utf-8")
        except (OSError, UnicodeDecodeError):
            text = ""
        if not text or versions[name] is None:
            return _Wheels(versions["pin"], versions["casadi"], "")
        records.append((f"{name} {versions[name]} {file}", text.encode()))
    return _Wheels(versions["pin"], versions["casadi"], wheels_digest(records))


def _wheels_from_metadata() -> _Wheels:
    """:class:`_Wheels` through ``importlib.metadata`` (the reference, and the fallback)."""
    import importlib.metadata

    records = []
    digest = ""
    for name, file in _WHEEL_FILES:
        try:
            distribution = importlib.metadata.distribution(name)
        except importlib.metadata.PackageNotFoundError:
            break
        text = distribution.read_text(file)
        if not text:
            break
        records.append((f"{name} {distribution.version} {file}", text.encode()))
    else:
        digest = wheels_digest(records)
    return _Wheels(importlib.metadata.version("pin"), importlib.metadata.version("casadi"), digest)


def _installed_wheels() -> _Wheels:
    """The installed wheels' versions and :func:`wheels_digest` (empty if a record is missing).

    Read from the ``.dist-info`` folders directly (about a millisecond), through
    ``importlib.metadata`` when they are not in plain folders of ``sys.path``.
    """
    return _wheels_from_folders() or _wheels_from_metadata()


def _cmeel_prefix() -> Path:
    """Return the ``cmeel.prefix`` directory that holds Pinocchio's headers and libraries."""
    for parent in Path(pinocchio.__file__).resolve().parents:
        if (parent / "include" / "pinocchio" / "config.hpp").is_file():
            return parent
    raise KernelError(
        f"cannot find Pinocchio's C++ headers above {pinocchio.__file__}; the kernel needs "
        "the PyPI wheel (pip install pin==" + SUPPORTED_VERSIONS["pin"] + "), which ships "
        "them under site-packages/cmeel.prefix/include"
    )


@functools.cache
def find_toolchain() -> Toolchain:
    """Locate the include and library directories of the installed ``pin`` and ``casadi``.

    Found once per process (the wheels do not change under a running interpreter); their
    versions and records are read from their ``.dist-info`` folders (about a millisecond,
    without importing ``importlib.metadata``). A failure is not remembered.

    Returns
    -------
    Toolchain
        Paths and versions used to compile the kernel.

    Raises
    ------
    KernelError
        If the headers or libraries are not where the wheels put them.
    """
    prefix = _cmeel_prefix()
    casadi_dir = Path(casadi.__file__).resolve().parent
    include_dirs = (prefix / "include", casadi_dir / "include", casadi_dir / "include" / "eigen3")
    library_dirs = (prefix / "lib", casadi_dir)
    expected = [
        include_dirs[1] / "casadi" / "casadi.hpp",
        include_dirs[2] / "Eigen" / "Core",
        library_dirs[0] / "libpinocchio_default.so",
        library_dirs[0] / "libboost_serialization.so",
        library_dirs[1] / "libcasadi.so",
    ]
    missing = [str(path) for path in expected if not path.exists()]
    if missing:
        raise KernelError(
            "the installed pin/casadi wheels lack files the kernel needs: "
            + ", ".join(missing)
            + "; reinstall them with pip install pin=={pin} casadi=={casadi}".format(
                **SUPPORTED_VERSIONS
            )
        )
    wheels = _installed_wheels()
    return Toolchain(
        include_dirs=include_dirs,
        library_dirs=library_dirs,
        pin_version=wheels.pin_version,
        casadi_version=wheels.casadi_version,
        wheels_digest=wheels.digest,
    )


def kernel_environment(toolchain: Toolchain) -> dict[str, str]:
    """The environment to run the kernel in: this one's wheel libraries first.

    A kernel built in another virtual environment with identical wheels (same cache key)
    then loads this environment's ``libpinocchio_default``, Boost and ``libcasadi``, even
    if the one it was built in has been removed.

    Parameters
    ----------
    toolchain : Toolchain
        The installed wheels (:func:`find_toolchain`).

    Returns
    -------
    dict of str to str
        A copy of ``os.environ`` with the toolchain's library folders prepended to
        ``LD_LIBRARY_PATH``.
    """
    environment = dict(os.environ)
    folders = [str(path) for path in toolchain.library_dirs]
    if environment.get("LD_LIBRARY_PATH"):
        folders.append(environment["LD_LIBRARY_PATH"])
    environment["LD_LIBRARY_PATH"] = os.pathsep.join(folders)
    return environment


def _source_dir() -> Path:
    return Path(__file__).resolve().parent


def _read_sources() -> dict[str, bytes]:
    sources = {}
    for name in (_HEADER, *_UNITS):
        path = _source_dir() / name
        try:
            sources[name] = path.read_bytes()
        except OSError as error:
            raise KernelError(
                f"the kernel's C++ source {path} is missing; reinstall fbl_pin "
                "(its wheel ships fbl_pin/symbolic/*.cpp and *.hpp)"
            ) from error
    return sources


def _compiler_command(compiler: str | None) -> list[str]:
    """Words of the C++ compiler command (``compiler``, ``$CXX`` or ``c++``), split like a shell."""
    command = compiler or os.environ.get("CXX") or "c++"
    try:
        words = shlex.split(command)
    except ValueError as error:
        raise KernelError(
            f"cannot parse the C++ compiler command {command!r} ({error}); quote it as a "
            'shell would (e.g. CXX="ccache g++")'
        ) from error
    return words or ["c++"]


@dataclass(frozen=True)
class _Probe:
    """Outcome of ``<compiler> --version``.

    Attributes
    ----------
    identity : str
        The compiler's identity (its ``--version`` output), part of the cache key; a
        placeholder if the compiler failed or could not be run.
    runnable : bool
        False if the compiler could not be started at all (missing, not executable).
    ok : bool
        True if it answered ``--version`` successfully.
    error : str
        Why it could not be run or failed (empty when ``ok``).
    """

    identity: str
    runnable: bool
    ok: bool
    error: str = ""


def _probe_compiler(command: Sequence[str]) -> _Probe:
    """Ask the compiler for its identity, without raising if it cannot be run."""
    import subprocess

    shown = shlex.join(command)
    try:
        result = subprocess.run(
            [*command, "--version"], capture_output=True, text=True, timeout=60, check=False
        )
    except (OSError, subprocess.TimeoutExpired) as error:
        return _Probe(f"{shown} (not runnable)", runnable=False, ok=False, error=str(error))
    if result.returncode != 0 or not result.stdout.strip():
        # A failing --version is not fatal: the compile step reports the real error.
        return _Probe(
            result.stdout.strip() or f"{shown} (rc {result.returncode})",
            runnable=True,
            ok=False,
            error=f"{shown} --version exited with status {result.returncode}",
        )
    return _Probe(result.stdout.strip(), runnable=True, ok=True)


def _cache_root(cache_dir: Path | None) -> Path:
    if cache_dir is not None:
        return Path(cache_dir)
    return cache_root() / "kernel"


def _cache_key(sources: dict[str, bytes], toolchain: Toolchain, compiler_id: str) -> str:
    digest = hashlib.sha256()
    for name in sorted(sources):
        digest.update(name.encode() + b"\0" + sources[name] + b"\0")
    # The wheels by content when their RECORDs are there (environments with identical
    # wheels share a build), else by where they are installed.
    wheels = (
        (toolchain.wheels_digest,)
        if toolchain.wheels_digest
        else tuple(str(path) for path in toolchain.include_dirs + toolchain.library_dirs)
    )
    for part in (
        toolchain.pin_version,
        toolchain.casadi_version,
        compiler_id,
        *_CXXFLAGS,
        *_DEFINES,
        *_LIBS,
        *_LDFLAGS,
        *wheels,
    ):
        digest.update(part.encode() + b"\0")
    return digest.hexdigest()[:20]


#: Longest a kernel may take to answer ``--version`` [s] (it answers in milliseconds).
_VERSION_TIMEOUT_S = 60.0


def version_line(toolchain: Toolchain) -> str:
    """What a kernel built for the installed wheels prints for ``--version``."""
    return f"pinocchio {toolchain.pin_version} casadi {toolchain.casadi_version}"


def ask_version(executable: Path, toolchain: Toolchain) -> subprocess.CompletedProcess[str]:
    """Run ``executable --version`` with this environment's wheel libraries first.

    Raises
    ------
    OSError
        If it cannot be started.
    subprocess.TimeoutExpired
        If it has not answered within :data:`_VERSION_TIMEOUT_S`.
    """
    import subprocess

    return subprocess.run(
        [str(executable), "--version"],
        capture_output=True,
        text=True,
        timeout=_VERSION_TIMEOUT_S,
        check=False,
        env=kernel_environment(toolchain),
    )


def _answers_version(executable: Path, toolchain: Toolchain) -> bool:
    """True if ``executable --version`` runs and names the installed pin and casadi."""
    import subprocess

    try:
        result = ask_version(executable, toolchain)
    except (OSError, subprocess.TimeoutExpired):
        return False
    return result.returncode == 0 and result.stdout.strip() == version_line(toolchain)


def entry_mismatch(entry: Path, toolchain: Toolchain | None = None) -> str | None:
    """Why the cache entry ``entry`` must not be used, or None if its executable is sound.

    The executable must exist and match the size and SHA-256 recorded in the entry's
    ``manifest.json`` at build time. A manifest written by an older fbl_pin, which records
    no size and hash, is accepted if the executable runs and names the installed ``pin``
    and ``casadi``; its size and hash are then added to the manifest (when the cache is
    writable), so later uses check them.

    Parameters
    ----------
    entry : Path
        ``<cache_dir>/<key>``.
    toolchain : Toolchain, optional
        Installed wheels; default :func:`find_toolchain`.

    Returns
    -------
    str or None
        A short reason (missing executable or manifest, other size or hash) or None.
    """
    executable = entry / _EXECUTABLE
    if not executable.is_file():
        return "its executable is missing"
    manifest = read_manifest(entry / _MANIFEST)
    if manifest is None:
        return "its manifest.json is missing or unreadable"
    if "sha256" not in manifest and "size" not in manifest:
        if not _answers_version(executable, toolchain or find_toolchain()):
            return "its executable does not run (and its manifest records no size and SHA-256)"
        try:
            write_manifest(entry / _MANIFEST, {**manifest, **file_fingerprint(executable)})
        except OSError:
            pass  # a read-only cache: checked by running it, as before
        return None
    if _verified_before(executable, manifest):
        return None
    reason = fingerprint_mismatch(executable, manifest)
    if reason is None:
        _remember_verified(executable, manifest)
    return reason


def _file_state(path: Path) -> dict[str, int]:
    """What any write to ``path`` changes: device, inode, size and both timestamps [ns]."""
    stat = path.stat()
    return {
        "dev": stat.st_dev,
        "ino": stat.st_ino,
        "size": stat.st_size,
        "mtime_ns": stat.st_mtime_ns,
        "ctime_ns": stat.st_ctime_ns,
    }


def _verified_before(executable: Path, manifest: dict[str, object]) -> bool:
    """True if the executable's SHA-256 matched ``manifest`` and the file is unchanged since.

    Hashing the 40 MB executable costs ~40 ms per process; a write, truncation,
    replacement or ``utime`` changes its inode, size or change time (``ctime``, which no
    user can set), so an unchanged state vouches for the hash checked then.
    """
    recorded = read_manifest(executable.with_name(_VERIFIED))
    try:
        state = _file_state(executable)
    except OSError:
        return False
    return (
        recorded is not None
        and recorded.get("sha256") == manifest.get("sha256")
        and recorded.get("state") == state
    )


def _remember_verified(executable: Path, manifest: dict[str, object]) -> None:
    """Record that ``executable`` matched ``manifest`` in its current state (best effort)."""
    try:
        state = _file_state(executable)
        write_manifest(
            executable.with_name(_VERIFIED), {"sha256": manifest.get("sha256"), "state": state}
        )
    except OSError:
        pass  # a read-only cache: the executable is hashed again by the next process


# Sound entries found in this process, by cache root, wheels and sources digest: a second
# search (kernel_is_built, then build_kernel) re-checks the entry instead of keying them all.
_found_entries: dict[tuple[Path, Toolchain, str], Path] = {}


def _find_built_entry(
    root: Path, sources: dict[str, bytes], toolchain: Toolchain, damaged: list[str] | None = None
) -> Path | None:
    """A sound entry built for these sources and wheels by any compiler, newest first.

    An entry's key hashes the sources, versions, flags, paths and compiler identity; the
    identity is recorded in its manifest, so the key can be recomputed without running
    any compiler and compared with the entry's folder name. Entries that match but fail
    :func:`entry_mismatch` are described in ``damaged``, if given. The entry found is
    remembered for the process and checked again by :func:`entry_mismatch` when asked again.
    """
    memo = (
        root,
        toolchain,
        hashlib.sha256(b"\0".join(sources[n] for n in sorted(sources))).hexdigest(),
    )
    remembered = _found_entries.get(memo)
    if remembered is not None and entry_mismatch(remembered, toolchain) is None:
        return remembered
    found = _search_built_entry(root, sources, toolchain, damaged)
    if found is not None:
        _found_entries[memo] = found
    return found


def _search_built_entry(
    root: Path, sources: dict[str, bytes], toolchain: Toolchain, damaged: list[str] | None
) -> Path | None:
    """:func:`_find_built_entry` without the memory: every entry of ``root`` is keyed."""
    try:
        entries = [path for path in root.iterdir() if path.is_dir() and path.name[0] != "."]
    except OSError:
        return None
    candidates = []
    for entry in entries:
        manifest = read_manifest(entry / _MANIFEST)
        compiler_id = manifest.get("compiler") if manifest else None
        if isinstance(compiler_id, str) and _cache_key(sources, toolchain, compiler_id) == (
            entry.name
        ):
            candidates.append(entry)
    candidates.sort(key=_built_at, reverse=True)
    for entry in candidates:
        reason = entry_mismatch(entry, toolchain)
        if reason is None:
            return entry
        if damaged is not None:
            damaged.append(f"{entry / _EXECUTABLE} is damaged ({reason})")
    return None


def _built_at(entry: Path) -> float:
    """Modification time of an entry's executable (0 if it cannot be read)."""
    try:
        return (entry / _EXECUTABLE).stat().st_mtime
    except OSError:
        return 0.0


def _remove_leftovers(root: Path, key: str) -> None:
    """Remove temporary folders of builds of ``key`` that died (the caller holds the lock)."""
    import shutil

    for path in root.glob(f".{key}-*"):
        if path.is_dir():
            shutil.rmtree(path, ignore_errors=True)


def _parallel_jobs(count: int) -> int:
    cpus = os.cpu_count() or 1
    try:
        available = os.sysconf("SC_AVPHYS_PAGES") * os.sysconf("SC_PAGE_SIZE")
    except (OSError, ValueError):
        available = cpus * _BYTES_PER_JOB
    return max(1, min(count, cpus, available // _BYTES_PER_JOB))


def _progress(message: str) -> None:
    print(f"fbl_pin: {message}", file=sys.stderr, flush=True)


def _failure(
    what: str, command: Sequence[str], output: str, toolchain: Toolchain, log: Path
) -> KernelError:
    """Make the KernelError of a failed build; the full compiler output goes to ``log``."""
    installed = {"pin": toolchain.pin_version, "casadi": toolchain.casadi_version}
    hint = ""
    if installed != SUPPORTED_VERSIONS:
        hint = (
            f"\nnote: installed versions {installed} differ from the supported "
            f"{SUPPORTED_VERSIONS}; install those (pip install pin=={SUPPORTED_VERSIONS['pin']} "
            f"casadi=={SUPPORTED_VERSIONS['casadi']})."
        )
    try:
        log.write_text(f"$ {' '.join(command)}\n{output}")
        where = f"full output in {log}"
    except OSError:
        where = "full output not saved"
    tail = output[-_STDERR_TAIL:]
    return KernelError(
        f"building the symbolic-dynamics kernel failed while {what} ({where}).\n"
        f"command: {' '.join(command)}\ncompiler output (last {len(tail)} characters):\n"
        f"{tail}{hint}"
    )


@dataclass(frozen=True)
class _UnitCost:
    """What compiling one translation unit cost (the compiler process's own rusage).

    Attributes
    ----------
    wall_seconds : float
        Elapsed time, inflated by other load on the machine.
    cpu_seconds : float
        User plus system CPU time of the compiler, which other load does not inflate.
    peak_rss_bytes : int
        Peak resident memory of the compiler process.
    """

    wall_seconds: float
    cpu_seconds: float
    peak_rss_bytes: int


def _reap(process: subprocess.Popen[bytes]) -> tuple[int, float, int] | None:
    """``(exit status, CPU seconds, peak RSS bytes)`` of a finished child; None while it runs."""
    pid, status, usage = os.wait4(process.pid, os.WNOHANG)
    if pid == 0:
        return None
    process.returncode = os.waitstatus_to_exitcode(status)
    return process.returncode, usage.ru_utime + usage.ru_stime, usage.ru_maxrss * 1024


def _compile(
    build: Path, command: Sequence[str], toolchain: Toolchain, failed_log: Path
) -> dict[str, _UnitCost]:
    """Compile every translation unit in ``build`` in parallel; return the cost of each."""
    import subprocess

    flags = [
        *_CXXFLAGS,
        *(f"-D{define}" for define in _DEFINES),
        *(f"-I{path}" for path in toolchain.include_dirs),
    ]
    jobs = _parallel_jobs(len(_UNITS))
    pending = list(_UNITS)
    running: dict[str, tuple[subprocess.Popen[bytes], float, list[str]]] = {}
    seconds: dict[str, _UnitCost] = {}
    logs: dict[str, Path] = {}
    try:
        while pending or running:
            while pending and len(running) < jobs:
                unit = pending.pop(0)
                argv = [*command, *flags, "-c", str(build / unit), "-o", str(build / f"{unit}.o")]
                logs[unit] = build / f"{unit}.log"
                with logs[unit].open("wb") as log:
                    try:
                        # Registered at once: a SIGTERM right after the start kills it too.
                        running[unit] = (
                            subprocess.Popen(argv, stdout=log, stderr=subprocess.STDOUT),
                            time.monotonic(),
                            argv,
                        )
                    except OSError as error:
                        raise _failure(
                            f"starting the compiler ({error})", argv, "", toolchain, failed_log
                        ) from error
            time.sleep(0.2)
            for unit, (process, start, argv) in list(running.items()):
                reaped = _reap(process)
                if reaped is None:
                    continue
                del running[unit]
                output = logs[unit].read_text(errors="replace")
                if reaped[0] != 0:
                    raise _failure(f"compiling {unit}", argv, output, toolchain, failed_log)
                cost = _UnitCost(time.monotonic() - start, reaped[1], reaped[2])
                seconds[unit] = cost
                _progress(
                    f"  compiled {unit} in {cost.wall_seconds:.0f} s ({cost.cpu_seconds:.0f} s "
                    f"CPU, {cost.peak_rss_bytes / 1e9:.1f} GB) ({len(seconds)}/{len(_UNITS)})"
                )
    finally:
        for process, _, _ in running.values():
            process.kill()
            process.wait()
    return seconds


def _link(build: Path, command: Sequence[str], toolchain: Toolchain, failed_log: Path) -> None:
    import subprocess

    argv = [
        *command,
        "-pthread",
        *_LDFLAGS,
        "-o",
        str(build / _EXECUTABLE),
        *(str(build / f"{unit}.o") for unit in _UNITS),
        *(f"-L{path}" for path in toolchain.library_dirs),
        *(f"-Wl,-rpath,{path}" for path in toolchain.library_dirs),
        *(f"-l{lib}" for lib in _LIBS),
    ]
    try:
        result = subprocess.run(argv, capture_output=True, text=True, check=False)
    except OSError as error:
        raise _failure(f"starting the linker ({error})", argv, "", toolchain, failed_log) from error
    if result.returncode != 0:
        raise _failure("linking", argv, result.stderr, toolchain, failed_log)


def _build_into(
    root: Path,
    key: str,
    sources: dict[str, bytes],
    command: Sequence[str],
    toolchain: Toolchain,
    compiler_id: str,
) -> Path:
    """Build a complete cache entry in a temporary directory and rename it to ``root/key``.

    The caller holds the entry's lock and has installed :func:`terminate_cleanly`, so the
    temporary directory is removed however the build ends (failure, ``SIGTERM``).
    """
    import shutil
    import tempfile

    build = Path(tempfile.mkdtemp(prefix=f".{key}-", dir=root))
    try:
        for name, text in sources.items():
            (build / name).write_bytes(text)
        jobs = _parallel_jobs(len(_UNITS))
        _progress(
            f"compiling the symbolic-dynamics kernel (Pinocchio on casadi::SX) into {root / key}."
            f" This happens once per pin/casadi/compiler version and takes 1-3 CPU minutes"
            f" in all, shared by {jobs} parallel job(s), and up to {2 * jobs} GB of RAM."
        )
        start = time.monotonic()
        failed_log = root / f"{key}-failed.log"
        seconds = _compile(build, command, toolchain, failed_log)
        _link(build, command, toolchain, failed_log)
        failed_log.unlink(missing_ok=True)
        for unit in _UNITS:
            (build / f"{unit}.o").unlink()
        total = time.monotonic() - start
        manifest = {
            "pin": toolchain.pin_version,
            "casadi": toolchain.casadi_version,
            "compiler": compiler_id,
            "flags": list(_CXXFLAGS),
            **file_fingerprint(build / _EXECUTABLE),
            "build_seconds": round(total, 1),
            "unit_seconds": {unit: round(cost.wall_seconds, 1) for unit, cost in seconds.items()},
            "unit_cpu_seconds": {
                unit: round(cost.cpu_seconds, 1) for unit, cost in seconds.items()
            },
            "unit_peak_rss_mb": {
                unit: round(cost.peak_rss_bytes / 1e6) for unit, cost in seconds.items()
            },
        }
        write_manifest(build / _MANIFEST, manifest)
        entry = root / key
        if entry.exists():  # forced rebuild: move the old entry aside, then replace it
            stale = Path(tempfile.mkdtemp(prefix=f".{key}-stale-", dir=root))
            entry.rename(stale / "old")
            shutil.rmtree(stale, ignore_errors=True)
        build.rename(entry)
        _progress(f"kernel built in {total:.0f} s: {entry / _EXECUTABLE}")
        return entry / _EXECUTABLE
    finally:
        shutil.rmtree(build, ignore_errors=True)


def build_kernel(
    force: bool = False, *, cache_dir: Path | None = None, compiler: str | None = None
) -> Path:
    """Build the kernel executable if it is not cached yet, and return its path.

    A cached executable is used only if its size and SHA-256 match its manifest; a
    damaged one is rebuilt. The compiler is only needed to build: when none is named (no
    ``compiler`` argument, no ``CXX``) or the named one cannot be run, a sound entry built
    for the same sources and ``pin``/``casadi`` versions (by whichever compiler its
    manifest names) is returned without running any compiler.

    Parameters
    ----------
    force : bool
        Rebuild even if a cache entry exists.
    cache_dir : Path, optional
        Cache root; default ``$XDG_CACHE_HOME/fbl_pin/kernel`` or ``~/.cache/fbl_pin/kernel``.
    compiler : str, optional
        C++ compiler command, split like a shell does; default ``$CXX`` or ``c++``.

    Returns
    -------
    Path
        The executable ``<cache_dir>/<key>/fbl_pin_kernel``.

    Raises
    ------
    KernelError
        If the wheels' headers are missing, the compiler cannot be run and no kernel is
        cached, the compiler fails (the message carries the end of its output, the whole
        of it is kept in ``<cache_dir>/<key>-failed.log``), or the cache folder cannot be
        written (the message names it).
    """
    toolchain = find_toolchain()
    sources = _read_sources()
    command = _compiler_command(compiler)
    root = _cache_root(cache_dir)
    damaged: list[str] = []
    searched = not force and compiler is None and not os.environ.get("CXX")
    if searched:
        # No compiler named: a sound kernel built for these sources and wheels is used
        # without running one (its identity only keys a new build), so a process that
        # finds the kernel cached starts no compiler at all.
        found = _find_built_entry(root, sources, toolchain, damaged)
        if found is not None:
            return found / _EXECUTABLE
    probe = _probe_compiler(command)
    if not probe.ok and not force and not searched:
        # Only building needs the compiler: use a kernel it (or another) built before.
        found = _find_built_entry(root, sources, toolchain, damaged)
        if found is not None:
            return found / _EXECUTABLE
    if not probe.runnable:
        cached = (
            f"the cached kernel {'; '.join(damaged)}"
            if damaged
            else (
                f"no kernel built for pin {toolchain.pin_version} and casadi "
                f"{toolchain.casadi_version} is cached in {root}"
            )
        )
        raise KernelError(
            f"the C++ compiler {shlex.join(command)!r} cannot be run ({probe.error}) and "
            f"{cached}; building the kernel needs one: install g++ "
            "(Debian/Ubuntu: apt-get install g++) or name a compiler with CXX"
        )
    key = _cache_key(sources, toolchain, probe.identity)
    entry = root / key
    executable = entry / _EXECUTABLE
    damage = entry_mismatch(entry, toolchain) if entry.exists() else "absent"
    if damage is None and not force:
        return executable
    try:
        with terminate_cleanly():
            root.mkdir(parents=True, exist_ok=True)

            def announce() -> None:
                _progress(f"waiting for another process that is building the kernel in {entry}")

            with exclusive_lock(root / f"{key}.lock", on_wait=announce) as waited:
                # Another process may have finished the build while this one waited.
                damage = entry_mismatch(entry, toolchain) if entry.exists() else "absent"
                if damage is None and (waited or not force):
                    return executable
                if damage != "absent" and not force:
                    _progress(f"the cached kernel {executable} is damaged ({damage}); rebuilding")
                _remove_leftovers(root, key)
                return _build_into(root, key, sources, command, toolchain, probe.identity)
    except OSError as error:
        remedy = "pass a writable cache_dir" if cache_dir is not None else XDG_REMEDY
        what = "the symbolic-dynamics kernel"
        if damage not in (None, "absent"):
            what += f" (the cached {executable} is damaged: {damage})"
        raise KernelError(unwritable_message(root, error, what, remedy)) from error


def kernel_is_built(cache_dir: Path | None = None) -> bool:
    """Whether a sound kernel for these sources and wheels is cached (no compiler is run).

    For callers that use the symbolic kernel only when it is already there (a fast path
    with a numeric fallback) and must never start its minutes-long first build.

    Parameters
    ----------
    cache_dir : Path, optional
        Cache root, as for :func:`build_kernel`.
    """
    try:
        return (
            _find_built_entry(_cache_root(cache_dir), _read_sources(), find_toolchain()) is not None
        )
    except (KernelError, OSError):
        return False
