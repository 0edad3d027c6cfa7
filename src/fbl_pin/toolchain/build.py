"""Compile generated C with the system compiler and load it back as a CasADi Function.

Shared libraries are cached per user (``$XDG_CACHE_HOME/fbl_pin/codegen`` or
``~/.cache/fbl_pin/codegen``) under the hash of their source, flags and compiler (its
command and ``--version``), so a law is compiled once, not once per run.

The cache does not trust its own files: next to every library a small manifest
(``lib<name>.so.manifest.json``, written atomically after the library) records its size
and SHA-256, and a library whose manifest is missing or does not match (a truncated copy,
a file overwritten with garbage) is rebuilt instead of being handed to the loader. A cache
folder that cannot be written raises :class:`~fbl_pin.exceptions.CompilationError` naming
it, and a build interrupted by ``SIGTERM`` removes its temporary folder.

:func:`cached_library` goes one step further for code that is costly to generate (the
compiled closed loop): it finds the library by the hash of what the C is generated *from*,
so that a later process loads it without generating C or starting a compiler. Its key
holds the compiler too, found without a subprocess (:func:`compiler_identity`: the command,
and the path, size and modification time of each program it names): another ``CC``, or a
compiler changed in place, misses it and goes through :func:`build_library`, which compiles
again unless the command and ``--version`` are those a library was built with.
"""

from __future__ import annotations

import functools
import hashlib
import os
import shlex
from collections.abc import Callable, Sequence
from pathlib import Path

import casadi as ca

from ..exceptions import CompilationError
from .c_source import CSource, generate_c
from .cache import (
    cache_root,
    exclusive_lock,
    file_fingerprint,
    fingerprint_mismatch,
    read_manifest,
    terminate_cleanly,
    unwritable_message,
    write_manifest,
)

#: Flags every generated file must compile with (the strictest the issue asks for).
STRICT_FLAGS = ("-std=c99", "-Wall", "-Wextra", "-Werror", "-pedantic")
#: Optimisation for shared libraries loaded back into Python.
OPTIMISATION = ("-O2",)

_MANIFEST_SUFFIX = ".manifest.json"
_INDEX = "index"
_LOCK = ".lock"
_SCRATCH_PREFIX = ".build-"


def _split_command(command: str, origin: str) -> list[str]:
    """Split a compiler command like a shell does (``ccache gcc``, quoted paths)."""
    try:
        return shlex.split(command)
    except ValueError as error:
        raise CompilationError(
            f"cannot parse the C compiler command {origin}={command!r} ({error}); "
            "quote it as a shell would"
        ) from error


def find_compiler() -> str:
    """Command of the C compiler: ``$CC`` if set, else ``cc``, ``gcc`` or ``clang``.

    ``CC`` is split like a shell does, so a launcher such as ``CC="ccache gcc"`` or
    ``CC="env gcc"`` works: the first word is the program looked up on ``PATH``, the
    others are its arguments.

    Returns
    -------
    str
        The command as shell words (:func:`shlex.join`), the program as an absolute path;
        :func:`compile_c` splits it back.

    Raises
    ------
    CompilationError
        If none is found (or ``CC`` cannot be parsed).
    """
    import shutil

    variable = os.environ.get("CC", "")
    words = _split_command(variable, "CC") if variable.strip() else []
    candidates = [words] if words else [["cc"], ["gcc"], ["clang"]]
    for candidate in candidates:
        found = shutil.which(candidate[0])
        if found:
            return shlex.join([found, *candidate[1:]])
    looked = ", ".join(shlex.join(candidate) for candidate in candidates)
    where = f" (CC={variable!r})" if words else ""
    raise CompilationError(
        f"no C compiler found (looked for {looked} on PATH{where}); install gcc "
        "(e.g. `apt-get install gcc`) or set CC to a C99 compiler"
    )


def compiler_identity(compiler: str) -> str:
    """The compiler command with the state of every program it names, without a subprocess.

    Part of :func:`cached_library`'s key. Each word of ``compiler`` that is a file or a
    program on ``PATH`` (the compiler, and behind a launcher such as ``ccache gcc`` the
    compiler too) adds its resolved path (symbolic links followed), size [bytes] and
    modification time [ns]: another compiler or one upgraded in place changes the key. A
    script that starts another compiler is known by its own file only.

    Parameters
    ----------
    compiler : str
        A command as :func:`find_compiler` returns it.

    Returns
    -------
    str
        One line for the command, then one per program found.
    """
    import shutil

    lines = [compiler]
    for word in _compiler_words(compiler):
        if word.startswith("-"):
            continue
        program = word if os.sep in word else shutil.which(word)
        if program is None:
            continue
        try:
            state = os.stat(program)
        except OSError:
            continue
        lines.append(f"{os.path.realpath(program)} {state.st_size} {state.st_mtime_ns}")
    return "\n".join(lines)


def _compiler_words(compiler: str) -> list[str]:
    """Words of a compiler command; a path to an existing file is one word even with spaces."""
    if os.path.isfile(compiler):
        return [compiler]
    words = _split_command(compiler, "compiler")
    if not words:
        raise CompilationError("the C compiler command is empty; set CC to a C99 compiler")
    return words


def compile_c(
    sources: Sequence[Path],
    output: Path,
    *,
    shared: bool = True,
    flags: Sequence[str] = OPTIMISATION,
    compiler: str | None = None,
) -> Path:
    """Compile C files into a shared library (or an executable) at ``output``.

    Parameters
    ----------
    sources : sequence of Path
        C files.
    output : Path
        The library or executable to write.
    shared : bool
        Build a shared library (``-fPIC -shared``) rather than an executable.
    flags : sequence of str
        Flags added to :data:`STRICT_FLAGS`.
    compiler : str, optional
        Compiler command, split like a shell does (``"ccache gcc"``); default
        :func:`find_compiler`.

    Returns
    -------
    Path
        ``output``.

    Raises
    ------
    CompilationError
        With the compiler's own message, if it fails.
    """
    import subprocess

    compiler = compiler or find_compiler()
    command = [*_compiler_words(compiler), *STRICT_FLAGS, *flags]
    if shared:
        command += ["-fPIC", "-shared"]
    command += [str(source) for source in sources] + ["-o", str(output), "-lm"]
    try:
        result = subprocess.run(command, capture_output=True, text=True, check=False)
    except OSError as error:
        raise CompilationError(f"cannot run the C compiler {compiler!r}: {error}") from error
    if result.returncode != 0:
        raise CompilationError(
            f"the C compiler failed (exit {result.returncode}) on {shlex.join(command)}:\n"
            f"{result.stderr.strip()}"
        )
    return output


def cache_folder() -> Path:
    """Folder holding compiled laws."""
    return cache_root() / "codegen"


def compile_function(
    function: ca.Function, name: str | None = None, *, flags: Sequence[str] = OPTIMISATION
) -> ca.Function:
    """``function`` compiled to C and loaded back (same ports, same numbers).

    The library is found through :func:`cached_library`, by the serialized Function: once
    built, later processes load it without generating C or running a compiler.

    Parameters
    ----------
    function : casadi.Function
        The function to compile.
    name : str, optional
        C identifier; the function's name by default.
    flags : sequence of str
        Extra compiler flags (optimisation).

    Raises
    ------
    CompilationError
        If the compiler is missing or fails, the cache cannot be written, or the built
        library cannot be loaded.
    """
    name = name or function.name()
    # Found by the serialized Function (a millisecond), not by its C (generating UR5's
    # law takes 7 ms): a later process loads the library without generating C or
    # starting a compiler (not even for --version).
    try:
        serialized = function.serialize()
    except RuntimeError:  # not serializable: found by its C, as by build_library
        library = build_library(_function_c(function, name), flags=flags)
    else:
        library = cached_library(
            ["compile_function", name, serialized], lambda: _function_c(function, name), flags=flags
        )
    try:
        return ca.external(name, str(library))
    except RuntimeError as error:
        raise CompilationError(
            f"cannot load the compiled library {library} ({error}); delete "
            f"{library.parent} to have it rebuilt"
        ) from error


def _function_c(function: ca.Function, name: str) -> CSource:
    """:func:`generate_c` of ``function``, or a :class:`CompilationError` saying why not."""
    callbacks = sorted(
        called.name()
        for called in function.find_functions()
        if called.class_name() == "CallbackInternal"
    )
    if function.class_name() == "CallbackInternal":
        callbacks.insert(0, function.name())
    if callbacks:
        raise CompilationError(
            f"cannot compile the Function {function.name()!r}: it calls the casadi.Callback "
            f"{', '.join(map(repr, callbacks))}, Python code that CasADi cannot generate C "
            "for; write it as SX or MX expressions to compile it"
        )
    try:
        return generate_c(function, name)
    except RuntimeError as error:
        raise CompilationError(
            f"CasADi cannot generate C for the Function {function.name()!r}: {error}"
        ) from error


def manifest_path(library: Path) -> Path:
    """Manifest of a cached library: ``lib<name>.so.manifest.json`` beside it."""
    return library.with_name(library.name + _MANIFEST_SUFFIX)


def library_mismatch(library: Path) -> str | None:
    """Why the cached ``library`` must not be loaded, or None if it is the one built.

    Parameters
    ----------
    library : Path
        A library in the cache (see :func:`build_library`).

    Returns
    -------
    str or None
        The reason (missing library, missing or unreadable manifest, other size or
        SHA-256 than recorded at build time); None when size and hash match.
    """
    if not library.is_file():
        return "it does not exist"
    manifest = read_manifest(manifest_path(library))
    if manifest is None:
        return "its manifest is missing or unreadable"
    return fingerprint_mismatch(library, manifest)


def build_library(code: CSource, *, flags: Sequence[str] = OPTIMISATION) -> Path:
    """Shared library compiled from ``code``, built once per content and flags (cached).

    A cached library is used only if its size and SHA-256 match its manifest; otherwise
    (truncated, overwritten, manifest missing) it is rebuilt in place. Parallel processes
    building the same library wait for each other (a file lock), and a build stopped by
    ``SIGTERM`` removes its temporary folder.

    Parameters
    ----------
    code : CSource
        Generated source and header.
    flags : sequence of str
        Compiler flags added to :data:`STRICT_FLAGS` (optimisation).

    Returns
    -------
    Path
        ``lib<name>.so`` in the cache folder (see :func:`cache_folder`).

    Raises
    ------
    CompilationError
        If no C compiler is found or it fails (the message carries the compiler's output),
        or the cache folder cannot be created or written (the message names it).
    """
    import tempfile

    compiler = find_compiler()
    version = _compiler_version(tuple(_compiler_words(compiler)))
    identity = [code.source, *flags, compiler, version]
    digest = hashlib.sha256("\0".join(identity).encode()).hexdigest()[:20]
    folder = cache_folder() / digest
    library = folder / f"lib{code.name}.so"
    if library_mismatch(library) is None:
        return library
    try:
        with terminate_cleanly():
            folder.mkdir(parents=True, exist_ok=True)
            with exclusive_lock(folder / _LOCK):
                # Another process may have built it while this one waited for the lock.
                if library_mismatch(library) is None:
                    return library
                with tempfile.TemporaryDirectory(
                    prefix=_SCRATCH_PREFIX, dir=folder, ignore_cleanup_errors=True
                ) as scratch:
                    source, _ = code.write(scratch)
                    built = compile_c(
                        [source], Path(scratch) / library.name, flags=flags, compiler=compiler
                    )
                    fingerprint = file_fingerprint(built)
                    # Atomic: no process ever loads a half-written library, and the
                    # manifest, written after it, only ever vouches for a complete one.
                    os.replace(built, library)
                    write_manifest(
                        manifest_path(library),
                        {
                            **fingerprint,
                            "library": library.name,
                            "compiler": compiler,
                            "compiler_version": version,
                            "flags": [*STRICT_FLAGS, *flags],
                        },
                    )
    except OSError as error:
        raise CompilationError(unwritable_message(folder, error, "the compiled law")) from error
    return library


@functools.lru_cache(maxsize=8)
def _compiler_version(command: tuple[str, ...]) -> str:
    """First line of ``<command> --version``, part of :func:`build_library`'s key.

    A compiler that says another version never reuses a library it did not build there;
    :func:`cached_library`, which must start no subprocess, keys by
    :func:`compiler_identity` instead.
    """
    import subprocess

    try:
        result = subprocess.run(
            [*command, "--version"], capture_output=True, text=True, check=False, timeout=30
        )
    except (OSError, subprocess.TimeoutExpired):
        return "unknown"
    lines = (result.stdout or result.stderr).splitlines()
    return lines[0] if result.returncode == 0 and lines else "unknown"


def _generator_identity() -> bytes:
    """What the C generated from given Functions depends on besides them: CasADi, this code."""
    here = Path(__file__).resolve().parent
    parts: list[bytes] = [ca.CasadiMeta.version().encode(), *(f.encode() for f in STRICT_FLAGS)]
    for module in ("c_source.py", "build.py"):
        try:
            parts.append((here / module).read_bytes())
        except OSError:
            parts.append(b"?")  # not readable: keyed by the CasADi version only
    return b"\0".join(parts)


def cached_library(
    identity: Sequence[str | bytes],
    generate: Callable[[], CSource],
    *,
    flags: Sequence[str] = OPTIMISATION,
) -> Path:
    """The library of ``generate()``, found without generating it when it was built before.

    ``identity`` must determine the generated C completely (the serialized CasADi
    Functions and the C templates it is generated from, for instance). Its hash, with the
    flags, the compiler (:func:`compiler_identity` of :func:`find_compiler`, no
    subprocess), the CasADi version and the generator's own source, indexes the library that
    :func:`build_library` built from ``generate()``: a later call -- in another process
    too -- checks that library against its manifest (size and SHA-256) and returns it
    without calling ``generate`` or running any compiler. Otherwise (first use, a damaged
    library, an index entry that cannot be read) the C is generated and built as by
    :func:`build_library`, and the index entry is written.

    Parameters
    ----------
    identity : sequence of str or bytes
        Everything the generated C depends on.
    generate : callable
        Generates the source (called only when the library must be built).
    flags : sequence of str
        Compiler flags added to :data:`STRICT_FLAGS` (optimisation).

    Returns
    -------
    Path
        The library in the cache folder (see :func:`cache_folder`).

    Raises
    ------
    CompilationError
        If no C compiler is found; as :func:`build_library` when the library must be built.
    """
    digest = hashlib.sha256(_generator_identity())
    compiler = compiler_identity(find_compiler())
    for part in (*identity, "\0flags", *flags, "\0compiler", compiler):
        digest.update(b"\0" + (part if isinstance(part, bytes) else part.encode()))
    entry = cache_folder() / _INDEX / f"{digest.hexdigest()[:32]}.json"
    recorded = read_manifest(entry)
    if recorded is not None and isinstance(recorded.get("library"), str):
        library = Path(recorded["library"])
        if library.parent.parent == cache_folder() and library_mismatch(library) is None:
            return library
    library = build_library(generate(), flags=flags)
    try:
        entry.parent.mkdir(parents=True, exist_ok=True)
        write_manifest(entry, {"library": str(library)})
    except OSError:
        pass  # an unwritable index: found by generating the C again next time
    return library


@functools.lru_cache(maxsize=1)
def host_cpu_identity() -> str:
    """The host's CPU, for the cache key of a library built with ``-march=native``.

    The machine (``uname -m``) with the model name and the instruction-set flags of
    ``/proc/cpuinfo``, or the processor of :mod:`platform` where that cannot be read: a
    cache folder shared between machines never hands one a library with instructions its
    CPU lacks. (``platform.processor()`` runs ``uname -p`` in a subprocess, some 3-10 ms
    of every process's start, so it is asked only without ``/proc/cpuinfo``.)
    """
    try:
        lines = Path("/proc/cpuinfo").read_text(errors="replace").splitlines()
    except OSError:
        lines = []
    wanted = ("model name", "flags", "Features", "CPU implementer", "CPU part")
    found = sorted({line.strip() for line in lines if line.split(":")[0].strip() in wanted})
    if not found:
        import platform

        found = [platform.processor()]
    return "\n".join([os.uname().machine, *found])
