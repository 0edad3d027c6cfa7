"""Running the compiled symbolic-dynamics kernel on one model (see :mod:`.kernel_build`).

The kernel reads a Pinocchio model written by ``pinocchio.Model.saveToBinary`` and writes
the ``casadi.Function`` objects of :data:`FUNCTION_NAMES`; when it is run, the executable is
checked (once per process) against the installed ``pin`` and ``casadi`` (the default one is
found by :func:`.kernel_build.build_kernel`, which checks the size and SHA-256 recorded when
it was built). The model and the output go through a temporary folder that is removed even
if the process receives ``SIGTERM`` meanwhile.

**Function cache.** What the default kernel writes for a model is kept in its cache entry,
``<entry>/functions/<model key>.casadi``, so that a later process loads it (a millisecond
for two_link, ~10 ms for UR5) instead of starting the kernel (20-70 ms). The entry's folder
name is the kernel's cache key (sources, wheels, compiler), and a rebuilt entry replaces
the folder, so the cached Functions are always those of the executable next to them. The
model key is the SHA-256 of the model's binary with every body's inertia set to zero: the
kernel replaces the inertias by symbolic parameters, so its output does not depend on them
(tests/test_kernel_function_cache.py checks that it is byte-identical), and the masses a
Monte Carlo draws share one file. Each file starts with a line holding the format tag
(``_FORMAT``, which names this key scheme) and the SHA-256 of the tag and the rest; a file
that does not match it (truncated, overwritten, written under another key scheme), does not
deserialize to the expected Functions, or whose Functions do not fit the model (the sizes
of ``q``, ``v``, ``a``, ``tau`` and ``params``) is regenerated, never used. Files are
written atomically; a cache that cannot be written only costs the next process a kernel
run.
"""

from __future__ import annotations

import hashlib
import threading
from pathlib import Path

import casadi
import pinocchio

from .._files import atomic_write
from ..exceptions import InvalidArgument, KernelError
from ..toolchain.cache import terminate_cleanly
from .kernel_build import (
    FUNCTION_NAMES,
    Toolchain,
    ask_version,
    build_kernel,
    find_toolchain,
    kernel_environment,
    version_line,
)

#: Longest a kernel run may take [s] (a 9-joint arm takes well under a second).
_RUN_TIMEOUT_S = 600.0

#: The folder of a kernel cache entry that holds its Functions, one file per model key.
FUNCTIONS_FOLDER = "functions"
#: The format and key scheme of a cached Functions file: hashed with its content, so a file
#: written under another scheme never matches. Change it whenever :func:`function_key` or
#: the file's layout changes.
_FORMAT = b"fbl_pin kernel functions v2 (key: model binary with zero inertias)"

_checked: set[Path] = set()
_default: list[Path] = []
# The default kernel's Functions by model key, loaded or generated in this process.
_generated: dict[str, dict[str, casadi.Function]] = {}
_generated_lock = threading.Lock()


def model_binary(model: pinocchio.Model) -> bytes:
    """The bytes ``model.saveToBinary`` writes to a file, made in memory (~0.3 ms for UR5)."""
    buffer = pinocchio.serialization.StreamBuffer()
    model.saveToBinary(buffer)
    return bytes(buffer.tobytes())


def function_key(model: pinocchio.Model) -> str:
    """SHA-256 (hex) of ``model``'s binary with every body's inertia set to zero.

    What the kernel's output depends on: everything in the model except the inertias, which
    it replaces by the symbolic ``params``. Models that differ only in masses, centres of
    mass or rotational inertias have the same key and the same Functions.
    """
    canonical = model.copy()
    for index in range(1, canonical.njoints):
        canonical.inertias[index] = pinocchio.Inertia.Zero()
    return hashlib.sha256(model_binary(canonical)).hexdigest()


def _default_executable() -> Path:
    """Return :func:`build_kernel`'s executable, resolved once per process."""
    if not _default:
        _default.append(build_kernel())
    return _default[0]


def _check_executable(executable: Path, toolchain: Toolchain) -> None:
    """Check once per process that the cached kernel runs and matches the installed wheels."""
    if executable in _checked:
        return
    import subprocess  # here: a process that finds its Functions cached never runs one

    advice = f"delete {executable.parent} or call fbl_pin.symbolic.build_kernel(force=True)"
    try:
        result = ask_version(executable, toolchain)
    except (OSError, subprocess.TimeoutExpired) as error:
        raise KernelError(
            f"the cached kernel {executable} cannot be run ({error}); {advice}"
        ) from error
    if result.returncode != 0:
        raise KernelError(
            f"the cached kernel {executable} does not start (was pin or casadi reinstalled "
            f"or the virtual environment moved?); {advice}.\n{result.stderr.strip()}"
        )
    expected = version_line(toolchain)
    if result.stdout.strip() != expected:
        raise KernelError(
            f"the cached kernel {executable} was built for '{result.stdout.strip()}' but "
            f"'{expected}' is installed; {advice}"
        )
    _checked.add(executable)


def run_kernel(
    model: pinocchio.Model, executable: Path | None = None
) -> dict[str, casadi.Function]:
    """Generate the symbolic Functions of one model with the compiled kernel.

    With the default kernel, the Functions of a model it has seen before (in this process,
    or in an earlier one through its entry's function cache, see the module's notes) are
    loaded instead of generated, without starting the kernel; models that differ only in
    their inertias share them.

    Parameters
    ----------
    model : pinocchio.Model
        A fixed-base model (revolute, continuous and prismatic joints; the caller checks).
        Each Function's ``q`` is Pinocchio's configuration, of ``model.nq`` entries (a
        continuous joint as its (cos, sin)); ``v``, ``a`` and ``tau`` have ``model.nv``.
    executable : Path, optional
        Kernel executable, always run; default :func:`build_kernel` (which builds it if
        needed), run only for a model whose Functions are not cached.

    Returns
    -------
    dict of str to casadi.Function
        The Functions listed in :data:`FUNCTION_NAMES`, keyed by name.

    Raises
    ------
    KernelError
        If the kernel cannot be built or run, or writes something unexpected.
    """
    if executable is not None:
        return _generate(model, executable)[1]
    key = function_key(model)
    with _generated_lock:
        functions = _generated.get(key)
        if functions is None:
            functions = _default_functions(model, key)
            _generated[key] = functions
    return dict(functions)


def _functions(serialized: bytes, what: str, executable: Path) -> dict[str, casadi.Function]:
    """The Functions of the kernel's serialized output, checked by name."""
    try:
        unpacked = casadi.StringDeserializer(serialized.decode("ascii")).unpack()
    except (RuntimeError, UnicodeDecodeError) as error:
        raise KernelError(f"cannot read {what}: {error}") from error
    functions = unpacked if isinstance(unpacked, list) else [unpacked]
    if not all(isinstance(function, casadi.Function) for function in functions):
        kinds = sorted({type(function).__name__ for function in functions})
        raise KernelError(
            f"{what} holds {', '.join(kinds)}, not casadi Functions; rebuild the kernel "
            f"{executable} with fbl_pin.symbolic.build_kernel(force=True)"
        )
    names = tuple(function.name() for function in functions)
    if names != FUNCTION_NAMES:
        raise KernelError(
            f"{what} holds Functions {names}, expected {FUNCTION_NAMES}; rebuild the kernel "
            f"{executable} with fbl_pin.symbolic.build_kernel(force=True)"
        )
    return dict(zip(names, functions, strict=True))


def _function_file(executable: Path, key: str) -> Path:
    return executable.parent / FUNCTIONS_FOLDER / f"{key}.casadi"


def _header(payload: bytes) -> bytes:
    """First line of a cached Functions file: ``_FORMAT``, and the SHA-256 of it and ``payload``."""
    digest = hashlib.sha256(_FORMAT + b"\n" + payload).hexdigest().encode()
    return _FORMAT + b" sha256=" + digest


def _fit_mismatch(functions: dict[str, casadi.Function], model: pinocchio.Model) -> str | None:
    """Which input of ``functions`` has another size than ``model``'s; None if all fit."""
    expected = {"q": model.nq, "v": model.nv, "a": model.nv, "tau": model.nv}
    expected["params"] = 10 * (model.njoints - 1)  # a 10-vector of inertial parameters per body
    for name, function in functions.items():
        for index in range(function.n_in()):
            port = function.name_in(index)
            if port in expected and function.size_in(index) != (expected[port], 1):
                return f"{name}'s {port} is {function.size_in(index)}, not ({expected[port]}, 1)"
    return None


def _read_cached(
    path: Path, executable: Path, model: pinocchio.Model
) -> dict[str, casadi.Function] | None:
    """The Functions cached in ``path``; None if absent, not matching its header or ``model``."""
    try:
        data = path.read_bytes()
    except OSError:
        return None
    header, newline, payload = data.partition(b"\n")
    if not newline or header != _header(payload):
        return None
    try:
        functions = _functions(payload, f"the cached Functions {path}", executable)
    except KernelError:
        return None
    return functions if _fit_mismatch(functions, model) is None else None


def _generate(model: pinocchio.Model, executable: Path) -> tuple[bytes, dict[str, casadi.Function]]:
    """Run ``executable`` (checked first) on ``model``: its output and the Functions in it."""
    toolchain = find_toolchain()
    _check_executable(executable, toolchain)
    with terminate_cleanly():
        output = _run(model, executable, toolchain)
    return output, _functions(output, f"the kernel's output for model {model.name!r}", executable)


def _default_functions(model: pinocchio.Model, key: str) -> dict[str, casadi.Function]:
    """The default kernel's Functions of ``model``: from its entry's cache, else generated."""
    executable = _default_executable()
    path = _function_file(executable, key)
    cached = _read_cached(path, executable, model)
    if cached is not None:
        return cached
    output, functions = _generate(model, executable)
    header = _header(output) + b"\n"
    try:
        atomic_write(path, lambda stream: stream.write(header + output))
    except (OSError, InvalidArgument):
        pass  # a read-only cache: the next process runs the kernel again
    return functions


def _run(model: pinocchio.Model, executable: Path, toolchain: Toolchain) -> bytes:
    """Run ``executable`` on ``model`` in a temporary folder; return what it wrote.

    It runs with this environment's wheel libraries first (:func:`.kernel_environment`),
    whichever environment with identical wheels built it. The output is the
    ``casadi.FileSerializer`` text of the Functions (ASCII).
    """
    import subprocess
    import tempfile

    try:
        scratch = tempfile.TemporaryDirectory(prefix="fbl_pin_kernel_", ignore_cleanup_errors=True)
    except OSError as error:
        raise KernelError(
            f"cannot create a temporary folder for the kernel's input and output ({error}); "
            "set TMPDIR to a writable folder"
        ) from error
    with scratch as tmp:
        model_path = Path(tmp) / "model.bin"
        output_path = Path(tmp) / "functions.casadi"
        model.saveToBinary(str(model_path))
        argv = [str(executable), str(model_path), str(output_path)]
        try:
            result = subprocess.run(
                argv,
                capture_output=True,
                text=True,
                timeout=_RUN_TIMEOUT_S,
                check=False,
                env=kernel_environment(toolchain),
            )
        except (OSError, subprocess.TimeoutExpired) as error:
            raise KernelError(f"running the kernel failed: {error}") from error
        if result.returncode != 0:
            raise KernelError(
                f"the kernel failed on model {model.name!r} (exit status {result.returncode}):"
                f"\n{result.stderr.strip()}"
            )
        try:
            return output_path.read_bytes()
        except OSError as error:
            raise KernelError(f"cannot read the kernel's output {output_path}: {error}") from error
