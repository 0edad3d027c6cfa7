"""Generated laws on embedded targets: single precision, aarch64 Linux under qemu-user.

Cross compilers and emulators come from Debian (``gcc-aarch64-linux-gnu``, ``qemu-user``);
a missing one is installed with apt-get when the tests run as root (CI, a fresh machine),
otherwise the test fails with the install command. Nothing here is skipped.
"""

from __future__ import annotations

import argparse
import fcntl
import os
import shutil
import subprocess
import tempfile
from pathlib import Path

import casadi as ca
import numpy as np
import pytest

from fbl_pin.cli.codegen import add_command
from fbl_pin.codegen import LAWS, compile_c, export_law, generate_law
from fbl_pin.codegen.accuracy import UNIT_ROUNDOFF, single_precision_bound
from fbl_pin.codegen.embedded import build_firmware, resource_report, run_firmware
from fbl_pin.codegen.laws import GeneratedLaw
from fbl_pin.exceptions import InvalidArgument
from fbl_pin.learning import train_nctc, train_nfl
from fbl_pin.toolchain.c_source import generate_c

pytestmark = pytest.mark.codegen

#: Debian package of each tool the tests run.
PACKAGES = {
    "aarch64-linux-gnu-gcc": ("gcc-aarch64-linux-gnu",),
    "qemu-aarch64": ("qemu-user",),
    "arm-none-eabi-gcc": ("gcc-arm-none-eabi", "libnewlib-arm-none-eabi"),
    "qemu-system-arm": ("qemu-system-arm",),
}
#: Recorded states per law and target (qemu-user runs them in well under a second).
STATES = 40


def tool(name: str) -> str:
    """Absolute path of ``name``, installed with apt-get first when missing and root."""
    found = shutil.which(name)
    if found is None and os.geteuid() == 0 and shutil.which("apt-get"):
        lock_path = Path(tempfile.gettempdir()) / "fbl_pin-embedded-install.lock"
        with open(lock_path, "w") as lock:
            fcntl.flock(lock, fcntl.LOCK_EX)
            if shutil.which(name) is None:
                environment = {**os.environ, "DEBIAN_FRONTEND": "noninteractive"}
                for command in (
                    ["apt-get", "update", "-qq"],
                    ["apt-get", "install", "-y", "-qq", *PACKAGES[name]],
                ):
                    subprocess.run(command, env=environment, capture_output=True, check=False)
        found = shutil.which(name)
    if found is None:
        pytest.fail(
            f"{name} is needed and was not found; install it with "
            f"`apt-get update && apt-get install -y {' '.join(PACKAGES[name])}`"
        )
    return found


@pytest.fixture(scope="module")
def networks(two_link):
    # Tiny trainings: the check is the generated C, not the network's accuracy.
    nctc, _ = train_nctc(two_link, seed=3, samples=500, iterations=5)
    nfl, _ = train_nfl(two_link, seed=3, samples=500, iterations=5)
    return {"nctc": nctc, "nfl": nfl, "nfl-ff": nfl}


def recorded_states(generated: GeneratedLaw, count: int, seed: int) -> np.ndarray:
    """States covering the workspace: rows q, v, y_d, dy_d, ddy_d (the example's input).

    Joint angles span a full turn, velocities ±2 rad/s; the last joint avoids the
    stretched arm (q = 0, π), where task-space FL of the two-link arm is singular.
    """
    rng = np.random.default_rng(seed)
    nq, ny = generated.controller.nq, generated.controller.output_dimension
    q = rng.uniform(-np.pi, np.pi, (count, nq))
    q[:, -1] = rng.choice([-1.0, 1.0], count) * rng.uniform(0.3, 2.8, count)
    v = rng.uniform(-2.0, 2.0, (count, nq))
    y_range = np.pi if generated.controller.joint_space else 1.0
    y_d = rng.uniform(-y_range, y_range, (count, ny))
    dy_d = rng.uniform(-2.0, 2.0, (count, ny))
    ddy_d = rng.uniform(-5.0, 5.0, (count, ny))
    return np.hstack([q, v, y_d, dy_d, ddy_d])


def python_torques(generated: GeneratedLaw, states: np.ndarray) -> np.ndarray:
    """The law evaluated by CasADi in Python with the example's gains and parameters.

    A stateful law (adaptive, nn-adaptive) starts from its initial state and carries
    ``state_next`` from row to row, as the example does.
    """
    function = generated.function
    state = getattr(generated.controller, "initial_state", np.zeros(0))
    torques = []
    for row in states:
        outputs = function.call([ca.DM(x) for x in law_inputs(generated, row, state)])
        torques.append(np.ravel(np.array(outputs[0])))
        if "state_next" in function.name_out():
            state = np.ravel(np.array(outputs[function.name_out().index("state_next")]))
    return np.array(torques)


def law_inputs(
    generated: GeneratedLaw, row: np.ndarray, state: np.ndarray | None = None
) -> list[np.ndarray]:
    nq, ny = generated.controller.nq, generated.controller.output_dimension
    split = np.split(row, np.cumsum([nq, nq, ny, ny]))
    named = dict(zip(("q", "v", "y_d", "dy_d", "ddy_d"), split, strict=True))
    named.update(
        kp=generated.controller.gains.kp,
        kv=generated.controller.gains.kv,
        params=generated.controller.params,
        state=np.zeros(0) if state is None else state,
    )
    return [named[port] for port in generated.function.name_in()]


def states_text(states: np.ndarray) -> str:
    return "\n".join(" ".join(repr(float(x)) for x in row) for row in states) + "\n"


def run_example(command: list[str], states: np.ndarray) -> np.ndarray:
    result = subprocess.run(
        [*command, "-", "0"], input=states_text(states), capture_output=True, text=True, timeout=60
    )
    assert result.returncode == 0, result.stderr
    return np.array([[float(x) for x in line.split()] for line in result.stdout.splitlines()])


def build_example(
    generated: GeneratedLaw, folder: Path, compiler: str, flags: tuple[str, ...]
) -> Path:
    source, _ = generated.code.write(folder)
    from fbl_pin.codegen import write_example

    example = write_example(generated, folder)
    return compile_c(
        [example, source], folder / "example", shared=False, flags=flags, compiler=compiler
    )


def elf_machine(path: Path) -> int:
    """``e_machine`` of an ELF file (62 x86-64, 183 aarch64, 40 ARM)."""
    header = path.read_bytes()[:20]
    assert header[:4] == b"\x7fELF"
    return int.from_bytes(header[18:20], "little")


# -- precision ----------------------------------------------------------------------------


def test_single_precision_has_no_double_arithmetic(two_link, ur5, networks, tmp_path):
    cases = [(two_link, law) for law in LAWS] + [(ur5, "ctc"), (ur5, "fl-thesis")]
    for robot, law in cases:
        generated = generate_law(robot, law, network=networks.get(law), precision="single")
        assert "#define casadi_real float" in generated.code.source
        assert "Precision: single (casadi_real is float)" in generated.code.header
        assert " float[" in generated.code.header and " double[" not in generated.code.header
        folder = tmp_path / f"{robot.name}_{law}"
        # -Wdouble-promotion: no float is promoted to double (no double libm call, no
        # double literal in float arithmetic); -Wfloat-conversion: no double is rounded.
        build_example(
            generated,
            folder,
            "cc",
            ("-O2", "-Wdouble-promotion", "-Wfloat-conversion"),
        )
        assert (folder / "example").is_file()
    double = generate_law(two_link, "ctc")
    assert "#define casadi_real double" in double.code.source
    assert "Precision: double (casadi_real is double)" in double.code.header


@pytest.mark.parametrize("precision", ["float", "half", "", "Double", None, 32])
def test_other_precisions_are_refused(two_link, tmp_path, precision):
    with pytest.raises(InvalidArgument, match="precision must be one of"):
        generate_law(two_link, "ctc", precision=precision)
    with pytest.raises(InvalidArgument, match="precision must be one of"):
        export_law(two_link, "ctc", tmp_path, precision=precision)
    assert not any(tmp_path.iterdir())


def test_cli_precision(two_link, tmp_path, capsys):
    parser = argparse.ArgumentParser()
    add_command(parser.add_subparsers())
    args = parser.parse_args(
        ["codegen", "--out", str(tmp_path), "--precision", "single", "--build", "--example"]
    )
    assert args.run(args) == 0
    assert "#define casadi_real float" in (tmp_path / "two_link_ctc.c").read_text()
    with pytest.raises(SystemExit):
        parser.parse_args(["codegen", "--precision", "quad"])
    assert "invalid choice" in capsys.readouterr().err


def test_constant_overflowing_float_is_refused():
    x = ca.SX.sym("x")
    huge = ca.Function("scaled", [x], [x * 1e39], ["x"], ["y"])
    with pytest.raises(InvalidArgument, match="overflows float"):
        generate_c(huge, precision="single")
    assert "e+38;" in generate_c(huge).source  # fine in double (1e39 printed 9.99...e+38)
    tiny = ca.Function("tiny", [x], [x * 1e-50], ["x"], ["y"])
    with pytest.raises(InvalidArgument, match="underflows"):
        generate_c(tiny, precision="single")


def test_network_whose_scaling_overflows_float_is_refused(two_link, networks):
    import copy

    model = copy.deepcopy(networks["nctc"])
    scaled = _scale_network_output(model, 1e40)
    with pytest.raises(InvalidArgument, match=r"single precision.*overflows float"):
        generate_law(two_link, "nctc", network=scaled, precision="single")
    generate_law(two_link, "nctc", network=scaled)  # double precision holds it


def _scale_network_output(model, factor: float):
    """The network with its torque range widened by ``factor`` (an output scaling > FLT_MAX)."""
    from fbl_pin.neural.scaling import MinMaxScaler

    scaler = model.output_scaler
    model.output_scaler = MinMaxScaler(
        scaler.low * factor, scaler.high * factor, limit=scaler.limit
    )
    return model


# -- aarch64 Linux under qemu-user ---------------------------------------------------------


def test_every_law_on_aarch64_equals_python(two_link, ur5, networks, tmp_path):
    compiler, qemu = tool("aarch64-linux-gnu-gcc"), tool("qemu-aarch64")
    cases = [(two_link, law) for law in LAWS] + [(ur5, "ctc"), (ur5, "fl")]
    for seed, (robot, law) in enumerate(cases):
        generated = generate_law(robot, law, network=networks.get(law))
        states = recorded_states(generated, STATES, seed)
        folder = tmp_path / f"{robot.name}_{law}"
        example = build_example(generated, folder, compiler, ("-O2", "-static"))
        assert elf_machine(example) == 183  # EM_AARCH64: really a cross-compiled binary
        torques = run_example([qemu, str(example)], states)
        expected = python_torques(generated, states)
        assert torques.shape == expected.shape
        # Same operations in the same order; -std=c99 (ISO C) keeps gcc from contracting
        # a*b+c into an FMA (-ffp-contract=off), so the torques are measured bit-identical
        # to the Python law (0.0). 1e-12 relative is the bar.
        scale = 1.0 + np.abs(expected)
        assert np.max(np.abs(torques - expected) / scale) <= 1e-12, (robot.name, law)


# -- single precision accuracy ------------------------------------------------------------


@pytest.mark.parametrize("robot_name", ["two_link", "ur5"])
def test_single_precision_within_running_error_bound(two_link, ur5, robot_name, tmp_path):
    """Float torques (host, gcc -O2) lie within a derived bound of the double law.

    The bound is the running error analysis of :mod:`fbl_pin.codegen.accuracy`: along
    the CasADi instruction list (the exact statements of the C), each value z carries a
    bound e_z on its float error; inputs and constants are rounded (u|x|, u = 2^-24),
    each + - * / and square adds the propagated operand errors and u|z| + 2^-150, and
    sin, cos, tanh add e_x + 4u|z| (2 ulp of libm). Then |tau_float - tau_double| <= e_tau
    element-wise. It is about 100-1000 u relative on these arms; the measured error is
    asserted below it and above a tenth of u (the float code really computes in float).
    """
    robot = {"two_link": two_link, "ur5": ur5}[robot_name]
    for law in ("ctc", "fl", "fl-thesis"):
        single = generate_law(robot, law, precision="single")
        states = recorded_states(single, STATES, seed=7)
        example = build_example(single, tmp_path / law, "cc", ("-O2",))
        torques = run_example([str(example)], states)
        for row, tau in zip(states, torques, strict=True):
            (value,), (bound,) = single_precision_bound(single.function, law_inputs(single, row))
            assert np.all(np.abs(tau - value) <= bound), (law, tau - value, bound)
        relative = np.max(np.abs(torques - python_torques(single, states))) / np.max(
            np.abs(torques)
        )
        assert UNIT_ROUNDOFF / 10 < relative < 1e-3, (law, relative)


# -- Cortex-M4F bare metal under qemu-system-arm (mps2-an386) ----------------------------


@pytest.mark.parametrize("robot_name", ["two_link", "ur5"])
def test_cortex_m4f_single_precision_within_bound(two_link, ur5, robot_name, tmp_path):
    """The float law on a Cortex-M4F (FPU, hard float, newlib's sinf/cosf) stays within
    the running error bound of :mod:`fbl_pin.codegen.accuracy` of the double law (see
    test_single_precision_within_running_error_bound for the bound)."""
    tool("arm-none-eabi-gcc"), tool("qemu-system-arm")
    robot = {"two_link": two_link, "ur5": ur5}[robot_name]
    for law in ("ctc", "fl-thesis"):
        single = generate_law(robot, law, precision="single")
        states = recorded_states(single, 12, seed=11)
        elf = build_firmware(single, states, tmp_path / law)
        assert elf_machine(elf) == 40  # EM_ARM
        rows, stack = run_firmware(elf)
        assert len(rows) == len(states)
        double = python_torques(generate_law(robot, law), states)
        for row, (status, tau), reference in zip(states, rows, double, strict=True):
            assert status == 0
            # the bound is for the float inputs the firmware holds: rows rounded to float
            inputs = law_inputs(single, row.astype(np.float32).astype(float))
            (value,), (bound,) = single_precision_bound(single.function, inputs)
            assert np.all(np.abs(np.array(tau) - value) <= bound), (law, tau, value, bound)
            relative = np.max(np.abs(np.array(tau) - reference)) / np.max(np.abs(reference))
            assert relative < 1e-3
        assert 0 < stack <= 4096


def test_two_link_fits_cortex_m4f_budget(two_link):
    """The issue's goal: two-link law <= 4 kB flash and <= 1 kB stack, single precision."""
    tool("arm-none-eabi-gcc")
    for law in ("ctc", "fl", "fl-thesis"):
        report = resource_report(generate_law(two_link, law, precision="single"), "cortex-m4f")
        assert report.flash <= 4096 and report.bss == 0, report.line()
        assert report.stack <= 1024, report.line()
        assert report.flops > 0 and report.sz_w > 0


# -- reentrancy and sanitizers (host) -----------------------------------------------------

THREADS_MAIN = r"""
/* Two threads evaluate the law on the same states with their own work arrays; the
 * results must equal a single-threaded run bit for bit. */
#include <pthread.h>
#include <stdio.h>
#include <string.h>
#include "fbl_firmware.h"

#define FBL_REPEAT 200
static casadi_real fbl_serial[FBL_STATES][FBL_NQ];

struct fbl_job { casadi_real tau[FBL_STATES][FBL_NQ]; };

static void* fbl_work(void* argument) {
  struct fbl_job* job = (struct fbl_job*)argument;
  int r, k;
  for (r = 0; r < FBL_REPEAT; ++r)
    for (k = 0; k < FBL_STATES; ++k)
      if (fbl_law(fbl_states[k], job->tau[k]) != 0) return argument;
  return NULL;
}

int main(void) {
  static struct fbl_job jobs[2];
  pthread_t threads[2];
  void* failed[2];
  int k, t;
  for (k = 0; k < FBL_STATES; ++k)
    if (fbl_law(fbl_states[k], fbl_serial[k]) != 0) return 3;
  for (t = 0; t < 2; ++t) pthread_create(&threads[t], NULL, fbl_work, &jobs[t]);
  for (t = 0; t < 2; ++t) pthread_join(threads[t], &failed[t]);
  for (t = 0; t < 2; ++t) {
    if (failed[t] != NULL) return 4;
    if (memcmp(jobs[t].tau, fbl_serial, sizeof fbl_serial) != 0) return 5;
  }
  puts("identical");
  return 0;
}
"""

NONFINITE_MAIN = r"""
/* The law's return code and torques on NaN, inf and huge inputs (any port). */
#include <math.h>
#include <stdio.h>
#include "fbl_firmware.h"

int main(void) {
  const casadi_real bad[4] = {(casadi_real)NAN, (casadi_real)INFINITY,
                              (casadi_real)-INFINITY, (casadi_real)1e300};
  casadi_real sample[FBL_NIN], tau[FBL_NQ];
  int b, i, j, status, finite;
  for (b = 0; b < 4; ++b)
    for (i = 0; i < FBL_NIN; ++i) {
      for (j = 0; j < FBL_NIN; ++j) sample[j] = fbl_states[0][j];
      sample[i] = bad[b];
      status = fbl_law(sample, tau);
      finite = 1;
      for (j = 0; j < FBL_NQ; ++j) finite = finite && isfinite(tau[j]);
      printf("%d %d %d %d\n", b, i, status, finite);
    }
  return 0;
}
"""

SANITIZE = (
    "-O1",
    "-g",
    "-fno-omit-frame-pointer",
    "-fsanitize=address,undefined",
    "-fno-sanitize-recover=all",
)


def host_harness(
    generated: GeneratedLaw, states: np.ndarray, main: str, folder: Path
) -> list[Path]:
    """The law, ``fbl_firmware.h`` (states and fbl_law) and a main, for the host."""
    from fbl_pin.codegen.embedded import firmware_states

    source, _ = generated.code.write(folder)
    double = generated.precision == "double"
    text = firmware_states(replace_precision(generated, "single"), states)
    if double:
        text = text.replace("f,", ",").replace("f}", "}")
    (folder / "fbl_firmware.h").write_text(text)
    (folder / "harness_main.c").write_text(main)
    return [source, folder / "harness_main.c"]


def replace_precision(generated: GeneratedLaw, precision: str) -> GeneratedLaw:
    import dataclasses

    return dataclasses.replace(generated, precision=precision)


def test_generated_law_has_no_mutable_static_state(two_link, ur5, networks, tmp_path):
    cases = [(two_link, law) for law in LAWS] + [(ur5, "ctc")]
    for robot, law in cases:
        for precision in ("double", "single"):
            generated = generate_law(robot, law, network=networks.get(law), precision=precision)
            for line in generated.code.source.splitlines():
                if line.startswith("static") and "(" not in line:
                    assert line.startswith("static const "), line
            source, _ = generated.code.write(tmp_path)
            obj = compile_c([source], tmp_path / "law.o", shared=False, flags=("-O2", "-c"))
            symbols = subprocess.run(["nm", str(obj)], capture_output=True, text=True, check=True)
            writable = [row for row in symbols.stdout.splitlines() if row.split()[-2] in "bBdD"]
            assert writable == [], (law, writable)  # no .data or .bss symbol at all


@pytest.mark.parametrize("precision", ["double", "single"])
def test_two_threads_give_identical_results_under_tsan(two_link, ur5, precision, tmp_path):
    for robot in (two_link, ur5):
        generated = generate_law(robot, "fl-thesis", precision=precision)
        states = recorded_states(generated, 16, seed=5)
        folder = tmp_path / robot.name
        folder.mkdir()
        sources = host_harness(generated, states, THREADS_MAIN, folder)
        program = compile_c(
            sources,
            folder / "threads",
            shared=False,
            flags=("-O1", "-g", "-fsanitize=thread", "-pthread", "-std=gnu99"),
        )
        result = subprocess.run(
            [str(program)],
            capture_output=True,
            text=True,
            timeout=60,
            env={**os.environ, "TSAN_OPTIONS": "halt_on_error=1 exitcode=66"},
        )
        assert result.returncode == 0 and "identical" in result.stdout, result.stderr[-3000:]


def test_sanitizers_clean_on_recorded_and_non_finite_inputs(two_link, ur5, tmp_path):
    """ASan + UBSan on the example (recorded states; nan/inf lines are refused, exit 1) and
    on the law itself with NaN, ±inf and 1e300 in every input: the law returns 0 (it never
    fails) and its torque is then non-finite (or huge-input garbage); a caller checks
    isfinite, as example_main.c does before printing."""
    for robot, law in ((two_link, "ctc"), (two_link, "fl-task"), (ur5, "fl")):
        generated = generate_law(robot, law)
        states = recorded_states(generated, 20, seed=9)
        folder = tmp_path / f"{robot.name}_{law}"
        example = build_example(generated, folder, "cc", SANITIZE)
        torques = run_example([str(example)], states)
        assert np.max(np.abs(torques - python_torques(generated, states))) <= 1e-9
        for bad in ("nan", "inf", "-inf"):
            line = states_text(states[:1]).split()
            line[0] = bad
            result = subprocess.run(
                [str(example), "-", "0"],
                input=" ".join(line) + "\n",
                capture_output=True,
                text=True,
                timeout=60,
            )
            assert result.returncode == 1 and "Sanitizer" not in result.stderr, result.stderr
        sources = host_harness(generated, states, NONFINITE_MAIN, folder)
        program = compile_c(sources, folder / "nonfinite", shared=False, flags=SANITIZE)
        result = subprocess.run([str(program)], capture_output=True, text=True, timeout=60)
        assert result.returncode == 0 and "runtime error" not in result.stderr, result.stderr
        rows = np.array([[int(x) for x in line.split()] for line in result.stdout.splitlines()])
        assert np.all(rows[:, 2] == 0)  # the return code stays 0 on non-finite input
        nan_rows = rows[rows[:, 0] == 0]
        # a NaN in q, v or a reference reaches the torque (it is never silently finite)
        used = nan_rows[nan_rows[:, 1] < 2 * robot.nq]
        assert np.all(used[:, 3] == 0)
