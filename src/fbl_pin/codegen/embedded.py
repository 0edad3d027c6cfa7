"""Generated laws on embedded targets: bare-metal Cortex-M4F firmware and resource reports.

Targets (:data:`TARGETS`) are the host, aarch64 Linux (Debian's ``gcc-aarch64-linux-gnu``,
static binaries run by ``qemu-aarch64``) and a Cortex-M4F (``gcc-arm-none-eabi`` with
newlib's libm, run on QEMU's ``mps2-an386`` board). :func:`write_firmware` writes a
bare-metal program evaluating a single-precision law on recorded states compiled into it
(``targets/``: start-up code, linker script, semihosting output); :func:`resource_report`
compiles a law for a target and measures its flash and RAM sections, its worst-case stack
(``-fstack-usage``), its work arrays and its floating-point operations.
"""

from __future__ import annotations

import shlex
import shutil
import subprocess
import tempfile
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from numpy.typing import ArrayLike

from .._files import output_folder
from ..exceptions import CompilationError, InvalidArgument
from ..toolchain import CSource, compile_c
from ..toolchain.c_source import FLT_MAX, flop_count
from ..toolchain.identifiers import c_comment_text
from .laws import GeneratedLaw


@dataclass(frozen=True)
class Target:
    """A compiler and its flags for one machine.

    Attributes
    ----------
    name : str
        ``host``, ``aarch64-linux`` or ``cortex-m4f``.
    compiler : str
        The C compiler's program.
    flags : tuple of str
        Flags for the target's code (CPU, FPU, ABI, optimisation).
    package : str
        The Debian package(s) providing the compiler (for the install hint).
    """

    name: str
    compiler: str
    flags: tuple[str, ...]
    package: str


#: Cortex-M4F: Thumb-2, single-precision FPU (fpv4-sp-d16), hard-float ABI, -O2.
CORTEX_M4F_FLAGS = (
    "-mcpu=cortex-m4",
    "-mthumb",
    "-mfpu=fpv4-sp-d16",
    "-mfloat-abi=hard",
    "-O2",
    "-ffunction-sections",
    "-fdata-sections",
)
#: The targets a law is reported for, by name.
TARGETS: dict[str, Target] = {
    "host": Target("host", "cc", ("-O2",), "gcc"),
    "aarch64-linux": Target(
        "aarch64-linux", "aarch64-linux-gnu-gcc", ("-O2",), "gcc-aarch64-linux-gnu"
    ),
    "cortex-m4f": Target("cortex-m4f", "arm-none-eabi-gcc", CORTEX_M4F_FLAGS, "gcc-arm-none-eabi"),
}
#: Files of the bare-metal program, shipped in ``targets/``.
FIRMWARE_FILES = (
    "startup_cortex_m4f.c",
    "firmware_main.c",
    "fbl_semihosting.h",
    "cortex_m4f.ld",
)
#: QEMU command line of the Cortex-M4F check (semihosting options and the ELF are added).
QEMU_CORTEX_M4F = (
    "qemu-system-arm",
    "-machine",
    "mps2-an386",
    "-cpu",
    "cortex-m4",
    "-nographic",
    "-monitor",
    "none",
    "-serial",
    "none",
    "-kernel",
)


@dataclass(frozen=True)
class ResourceReport:
    """What a law costs on one target.

    Attributes
    ----------
    law, target, precision : str
        The law's C name, the target's name and ``double`` or ``single``.
    text, data, bss : int
        Section sizes of the law's object file [bytes] (``size``): code and constants
        (flash), initialised data (flash and RAM), zeroed data (RAM).
    stack : int
        Worst-case stack of one call of ``<law>_eval`` [bytes]: the sum of the frames of
        every function in the law's file from ``-fstack-usage`` (the call chain
        ``_eval`` → ``<law>`` → its body is a subset; no recursion), libm excluded.
    sz_arg, sz_res, sz_iw, sz_w : int
        CasADi work-array sizes (entries); ``_eval`` keeps them on its stack.
    instructions, flops : int
        CasADi instructions, and those that are floating-point operations.
    """

    law: str
    target: str
    precision: str
    text: int
    data: int
    bss: int
    stack: int
    sz_arg: int
    sz_res: int
    sz_iw: int
    sz_w: int
    instructions: int
    flops: int

    @property
    def flash(self) -> int:
        """Flash taken by the law: ``.text`` + ``.data`` [bytes]."""
        return self.text + self.data

    def line(self) -> str:
        """One line of text for a report."""
        return (
            f"{self.law} on {self.target} ({self.precision}): text {self.text} B, data "
            f"{self.data} B, bss {self.bss} B, stack {self.stack} B; work arrays sz_w "
            f"{self.sz_w}, sz_iw {self.sz_iw}, sz_arg {self.sz_arg}, sz_res {self.sz_res}; "
            f"{self.flops} flops ({self.instructions} instructions)"
        )


def find_tool(program: str, package: str) -> str:
    """Absolute path of ``program`` on PATH.

    Raises
    ------
    CompilationError
        If it is missing, with the Debian install command.
    """
    found = shutil.which(program)
    if found is None:
        raise CompilationError(
            f"{program} was not found on PATH; install it with "
            f"`apt-get update && apt-get install -y {package}`"
        )
    return found


def resource_report(generated: GeneratedLaw, target: str = "cortex-m4f") -> ResourceReport:
    """Compile ``generated`` for ``target`` and measure it (see :class:`ResourceReport`).

    Parameters
    ----------
    generated : GeneratedLaw
        The law (``precision="single"`` for a Cortex-M4F, whose FPU is single precision).
    target : str
        One of :data:`TARGETS`.

    Raises
    ------
    InvalidArgument
        If the target is unknown.
    CompilationError
        If its compiler (or ``size``) is missing or fails.
    """
    if target not in TARGETS:
        raise InvalidArgument(f"unknown target {target!r}; choose one of {sorted(TARGETS)}")
    spec = TARGETS[target]
    compiler = find_tool(spec.compiler, spec.package)
    size_tool = _size_tool(compiler)
    function = generated.function
    with tempfile.TemporaryDirectory(prefix="fbl_pin-report-") as scratch:
        folder = Path(scratch)
        source, _ = generated.code.write(folder)
        obj = folder / f"{generated.name}.o"
        compile_c(
            [source],
            obj,
            shared=False,
            flags=(*spec.flags, "-fstack-usage", "-c"),
            compiler=compiler,
        )
        text, data, bss = _sizes(size_tool, obj)
        stack = _stack_usage(obj.with_suffix(".su"))
    return ResourceReport(
        law=generated.name,
        target=target,
        precision=generated.precision,
        text=text,
        data=data,
        bss=bss,
        stack=stack,
        sz_arg=int(function.sz_arg()),
        sz_res=int(function.sz_res()),
        sz_iw=int(function.sz_iw()),
        sz_w=int(function.sz_w()),
        instructions=int(function.n_instructions()),
        flops=flop_count(function),
    )


def _size_tool(compiler: str) -> str:
    """``size`` of the compiler's binutils (``arm-none-eabi-size`` beside ``...-gcc``)."""
    name = Path(compiler).name
    prefix = name[: -len("gcc")] if name.endswith("gcc") else ""
    found = shutil.which(f"{prefix}size") or shutil.which("size")
    if found is None:
        raise CompilationError("size was not found; install binutils (`apt-get install binutils`)")
    return found


def _sizes(size_tool: str, path: Path) -> tuple[int, int, int]:
    result = subprocess.run([size_tool, str(path)], capture_output=True, text=True, check=False)
    lines = result.stdout.splitlines()
    if result.returncode != 0 or len(lines) < 2:
        raise CompilationError(f"{size_tool} failed on {path}: {result.stderr.strip()}")
    text, data, bss = (int(value) for value in lines[1].split()[:3])
    return text, data, bss


def _stack_usage(path: Path) -> int:
    """Sum of the frames in a ``-fstack-usage`` file (an upper bound of any call chain)."""
    total = 0
    for line in path.read_text().splitlines():
        fields = line.split("\t")
        if len(fields) >= 3:
            if "dynamic" in fields[2] and "bounded" not in fields[2]:
                raise CompilationError(f"unbounded dynamic stack in {line!r}")
            total += int(fields[1])
    return total


def firmware_states(generated: GeneratedLaw, states: ArrayLike) -> str:
    """``fbl_firmware.h``: the law's call and the recorded states as a C array of floats.

    Parameters
    ----------
    generated : GeneratedLaw
        A single-precision law.
    states : array_like
        One row per state: q, v, y_d, dy_d, ddy_d (the example's input line; q has the
        law's configuration size).

    Raises
    ------
    InvalidArgument
        If the law is not single precision, the states have the wrong width, or a number
        is not finite or overflows float.
    """
    if generated.precision != "single":
        raise InvalidArgument("the Cortex-M4F firmware needs a law with precision='single'")
    controller, function, name = generated.controller, generated.function, generated.name
    nq, ny = controller.nq, controller.output_dimension
    rows = np.atleast_2d(np.asarray(states, dtype=float))
    nc = generated.configuration_size  # q: nq angles, or Pinocchio's configuration
    width = nc + nq + 3 * ny
    if rows.ndim != 2 or rows.shape[1] != width or rows.shape[0] == 0:
        raise InvalidArgument(f"states must have {width} numbers per row; got {rows.shape}")
    if "state" in function.name_in():
        raise InvalidArgument(
            f"law {generated.law!r} is stateful (its state is updated every sample); the "
            "firmware replays independent recorded states: use export_law(..., example=True), "
            "whose example carries the state"
        )
    offsets = {"q": 0, "v": nc, "y_d": nc + nq, "dy_d": nc + nq + ny, "ddy_d": nc + nq + 2 * ny}
    constants, arguments = [], []
    for port in function.name_in():
        if port in offsets:
            arguments.append(f"sample + {offsets[port]}")
            continue
        values = {
            "kp": controller.gains.kp,
            "kv": controller.gains.kv,
            "params": controller.params,
        }[port]
        constants.append(f"static const casadi_real fbl_{port}[{values.size}] = {_floats(values)};")
        arguments.append(f"fbl_{port}")
    outputs = list(function.name_out())[1:]
    state_rows = ",\n".join("    " + _floats(row) for row in rows)
    lines = [
        f"/* fbl_firmware.h: the law {name} and {rows.shape[0]} recorded states "
        "(generated by fbl_pin). */",
        "#ifndef FBL_FIRMWARE_H",
        "#define FBL_FIRMWARE_H",
        "",
        f'#include "{name}.h"',
        "",
        f"#define FBL_NQ {nq}",
        f"#define FBL_NIN {width}",
        f"#define FBL_STATES {rows.shape[0]}",
        "",
        *constants,
        f"static const casadi_real fbl_states[FBL_STATES][FBL_NIN] = {{\n{state_rows}}};",
        "",
        "static int fbl_law(const casadi_real* sample, casadi_real* tau) {",
        *(
            f"  casadi_real {output}[{function.nnz_out(function.index_out(output))}];"
            for output in outputs
        ),
        *(f"  (void){output};" for output in outputs),
        f"  return {name}_eval({', '.join([*arguments, 'tau', *outputs])});",
        "}",
        "",
        "#endif /* FBL_FIRMWARE_H */",
        "",
    ]
    return "\n".join(lines)


def _floats(values: ArrayLike) -> str:
    numbers = np.ravel(np.asarray(values, dtype=float))
    if not np.all(np.isfinite(numbers)) or np.any(np.abs(numbers) > FLT_MAX):
        raise InvalidArgument(f"cannot write {numbers} as finite floats")
    return "{" + ", ".join(f"{float(value)!r}f" for value in numbers) + "}"


def write_firmware(generated: GeneratedLaw, states: ArrayLike, folder: str | Path) -> list[Path]:
    """Write the Cortex-M4F program of ``generated`` on ``states`` into ``folder``.

    Returns
    -------
    list of Path
        The C sources to compile (law, start-up, main); the linker script
        ``cortex_m4f.ld`` and the headers are beside them.
    """
    folder = output_folder(folder)
    source, _ = generated.code.write(folder)
    (folder / "fbl_firmware.h").write_text(firmware_states(generated, states))
    shipped = Path(__file__).with_name("targets")
    for name in FIRMWARE_FILES:
        (folder / name).write_text((shipped / name).read_text())
    return [source, folder / "startup_cortex_m4f.c", folder / "firmware_main.c"]


def build_firmware(
    generated: GeneratedLaw, states: ArrayLike, folder: str | Path, *, compiler: str | None = None
) -> Path:
    """Compile the Cortex-M4F program (:func:`write_firmware`) into ``folder/firmware.elf``.

    Raises
    ------
    CompilationError
        If ``arm-none-eabi-gcc`` is missing or fails.
    """
    spec = TARGETS["cortex-m4f"]
    compiler = compiler or find_tool(spec.compiler, spec.package)
    sources = write_firmware(generated, states, folder)
    folder = Path(folder)
    flags = (
        *spec.flags,
        "-Wdouble-promotion",
        "-nostartfiles",
        "--specs=nano.specs",
        f"-T{folder / 'cortex_m4f.ld'}",
        "-Wl,--gc-sections",
    )
    return compile_c(sources, folder / "firmware.elf", shared=False, flags=flags, compiler=compiler)


def run_firmware(elf: Path, *, timeout: float = 30.0) -> tuple[list[tuple[int, list[float]]], int]:
    """Run a firmware on QEMU's mps2-an386 and parse what it prints.

    Returns
    -------
    (list of (int, list of float), int)
        Per state the law's return code (0 success) and its torques; the stack the calls
        used [bytes].

    Raises
    ------
    CompilationError
        If ``qemu-system-arm`` is missing, or the firmware fails or prints garbage.
    """
    qemu = find_tool("qemu-system-arm", "qemu-system-arm")
    with tempfile.TemporaryDirectory(prefix="fbl_pin-qemu-") as scratch:
        output = Path(scratch) / "semihosting.txt"
        semihosting = [
            "-chardev",
            f"file,id=fbl_semihosting,path={output}",
            "-semihosting-config",
            "enable=on,target=native,chardev=fbl_semihosting",
        ]
        command = [qemu, *QEMU_CORTEX_M4F[1:-1], *semihosting, "-kernel", str(elf)]
        try:
            result = subprocess.run(
                command,
                capture_output=True,
                text=True,
                timeout=timeout,
                check=False,
                stdin=subprocess.DEVNULL,
            )
        except subprocess.TimeoutExpired as error:
            raise CompilationError(f"the firmware did not stop within {timeout} s") from error
        text = output.read_text() if output.is_file() else ""
    if result.returncode != 0:
        raise CompilationError(
            f"the firmware failed (exit {result.returncode}) on {shlex.join(command)}:\n"
            f"{text[-2000:]}{result.stderr[-2000:]}"
        )
    rows: list[tuple[int, list[float]]] = []
    stack = -1
    for line in text.splitlines():
        words = line.split()
        if words[:1] == ["tau"]:
            bits = np.array([int(word, 16) for word in words[2:]], dtype=np.uint32)
            rows.append((int(words[1]), [float(x) for x in bits.view(np.float32)]))
        elif words[:1] == ["stack"]:
            stack = int(words[1], 16)
    if stack < 0 or not rows:
        raise CompilationError(f"unexpected firmware output:\n{text[-2000:]}")
    return rows, stack


def format_reports(reports: Sequence[ResourceReport]) -> str:
    """A Markdown table of reports."""
    header = (
        "| law | target | precision | .text B | .data B | .bss B | stack B | sz_w | sz_iw "
        "| flops |\n|---|---|---|---:|---:|---:|---:|---:|---:|---:|"
    )
    body = [
        f"| {r.law} | {r.target} | {r.precision} | {r.text} | {r.data} | {r.bss} | {r.stack} "
        f"| {r.sz_w} | {r.sz_iw} | {r.flops} |"
        for r in reports
    ]
    return "\n".join([header, *body])


def with_report(code: CSource, reports: Sequence[ResourceReport]) -> CSource:
    """``code`` with the reports' lines added to its header's documentation comment."""
    lines = "".join(f" * Resources: {c_comment_text(report.line())}.\n" for report in reports)
    header = code.header.replace(" */\n", lines + " */\n", 1)
    return CSource(code.name, code.source, header)
