"""Running the compiled symbolic-dynamics kernel on one model (see :mod:`.kernel_build`).

The kernel reads a Pinocchio model written by ``pinocchio.Model.saveToBinary`` and writes
the ``casadi.Function`` objects of :data:`FUNCTION_NAMES`; the executable is checked once
per process against the installed ``pin`` and ``casadi`` (the default one also against the
size and SHA-256 recorded when it was built, see :func:`.kernel_build.build_kernel`). The
model and the output go through a temporary folder that is removed even if the process
receives ``SIGTERM`` meanwhile.
"""

from __future__ import annotations

import subprocess
import tempfile
from pathlib import Path

import casadi
import pinocchio

from ..exceptions import KernelError
from ..toolchain.cache import terminate_cleanly
from .kernel_build import (
    FUNCTION_NAMES,
    Toolchain,
    build_kernel,
    find_toolchain,
    kernel_environment,
)

#: Longest a kernel run may take [s] (a 9-joint arm takes well under a second).
_RUN_TIMEOUT_S = 600.0

_checked: set[Path] = set()
_default: list[Path] = []


def _default_executable() -> Path:
    """Return :func:`build_kernel`'s executable, resolved once per process."""
    if not _default:
        _default.append(build_kernel())
    return _default[0]


def _check_executable(executable: Path, toolchain: Toolchain) -> None:
    """Check once per process that the cached kernel runs and matches the installed wheels."""
    if executable in _checked:
        return
    advice = f"delete {executable.parent} or call fbl_pin.symbolic.build_kernel(force=True)"
    try:
        result = subprocess.run(
            [str(executable), "--version"],
            capture_output=True,
            text=True,
            timeout=60,
            check=False,
            env=kernel_environment(toolchain),
        )
    except OSError as error:
        raise KernelError(
            f"the cached kernel {executable} cannot be run ({error}); {advice}"
        ) from error
    if result.returncode != 0:
        raise KernelError(
            f"the cached kernel {executable} does not start (was pin or casadi reinstalled "
            f"or the virtual environment moved?); {advice}.\n{result.stderr.strip()}"
        )
    expected = f"pinocchio {toolchain.pin_version} casadi {toolchain.casadi_version}"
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

    Parameters
    ----------
    model : pinocchio.Model
        A fixed-base model (revolute, continuous and prismatic joints; the caller checks).
        Each Function's ``q`` is Pinocchio's configuration, of ``model.nq`` entries (a
        continuous joint as its (cos, sin)); ``v``, ``a`` and ``tau`` have ``model.nv``.
    executable : Path, optional
        Kernel executable; default :func:`build_kernel` (which builds it if needed).

    Returns
    -------
    dict of str to casadi.Function
        The Functions listed in :data:`FUNCTION_NAMES`, keyed by name.

    Raises
    ------
    KernelError
        If the kernel cannot be built or run, or writes something unexpected.
    """
    toolchain = find_toolchain()
    if executable is None:
        executable = _default_executable()
    _check_executable(executable, toolchain)
    with terminate_cleanly():
        functions = _run(model, executable, toolchain)
    names = tuple(function.name() for function in functions)
    if names != FUNCTION_NAMES:
        raise KernelError(
            f"the kernel wrote Functions {names}, expected {FUNCTION_NAMES}; "
            f"rebuild it with fbl_pin.symbolic.build_kernel(force=True)"
        )
    return dict(zip(names, functions, strict=True))


def _run(model: pinocchio.Model, executable: Path, toolchain: Toolchain) -> list[casadi.Function]:
    """Run ``executable`` on ``model`` in a temporary folder; return the Functions it wrote.

    It runs with this environment's wheel libraries first (:func:`.kernel_environment`),
    whichever environment with identical wheels built it.
    """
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
            functions: list[casadi.Function] = casadi.FileDeserializer(str(output_path)).unpack()
        except RuntimeError as error:
            raise KernelError(f"cannot read the kernel's output {output_path}: {error}") from error
    return functions
