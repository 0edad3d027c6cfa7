"""Generated C that takes Pinocchio's configuration: ``configuration="pinocchio"``.

On kinova (3 continuous joints: nq = 9, nv = 6) the law's ``q`` port holds Pinocchio's
configuration, (cos θ, sin θ) per continuous joint, and v, the references and tau keep
nv = 6 entries; the header says so. The C is compiled by the system compiler with the
strict flags (-std=c99 -Wall -Wextra -Werror -pedantic) and compared with the angle-port
C and with the Python law; then a pair off the unit circle, the shipped example reading
9 + 6 numbers of state, the CLI flag, an arm without continuous joints, and bad input.
"""

from __future__ import annotations

import subprocess
from pathlib import Path

import casadi as ca
import numpy as np
import pytest

import fbl_pin as fp
from example_program import example_torques
from fbl_pin.cli import main
from fbl_pin.codegen import (
    CONFIGURATIONS,
    compile_c,
    export_law,
    generate_law,
    law_function,
    pinocchio_configuration_port,
)
from fbl_pin.codegen.embedded import firmware_states

#: ω_n = 20 rad/s, critically damped: K_p = 400 [1/s²], K_v = 40 [1/s]
GAINS = fp.Gains.from_natural_frequency(6, 20.0)
PORT_GAINS = (GAINS.kp, GAINS.kv)


@pytest.fixture(scope="module")
def kinova() -> fp.Robot:
    return fp.load_robot("kinova", geometry=False)


def random_states(count: int, seed: int) -> tuple[np.ndarray, ...]:
    """Angles over two turns (every continuous joint crosses ±π), velocities, references."""
    rng = np.random.default_rng(seed)
    angles = rng.uniform(-2 * np.pi, 2 * np.pi, (count, 6))
    v, y_d, dy_d, ddy_d = (rng.uniform(-2.0, 2.0, (count, 6)) for _ in range(4))
    return angles, v, y_d, dy_d, ddy_d


def scale(torque: np.ndarray) -> float:
    return 1.0 + float(np.max(np.abs(torque)))


@pytest.mark.parametrize("law", ["fl", "ctc"])
def test_pinocchio_ports_compile_strictly_and_equal_the_angle_ports_and_python(
    kinova, tmp_path: Path, law: str
):
    by_angles = generate_law(kinova, law, GAINS, name=f"kinova_{law}_angles")
    by_pinocchio = generate_law(
        kinova, law, GAINS, name=f"kinova_{law}_pin", configuration="pinocchio"
    )
    function = by_pinocchio.function
    assert (function.nnz_in(0), function.nnz_in(1), function.nnz_out(0)) == (9, 6, 6)
    assert by_pinocchio.configuration_size == 9 and by_angles.configuration_size == 6
    header = by_pinocchio.code.header
    assert "q is Pinocchio's configuration, nq = 9 entries" in header
    assert "q[0], q[1] = cos, sin of 'j2s6s200_joint_1'" in header
    assert "q[4], q[5] = cos, sin of 'j2s6s200_joint_4'" in header
    assert "have nv = 6 entries, one per joint" in header
    for port, size in (("q", 9), ("v", 6), ("tau", 6)):
        assert f"{port:<12} double[{size}]" in header
    assert "atan2(sin, cos)" in header and "any finite q gives a finite torque" in header

    sources = [by_angles.code.write(tmp_path)[0], by_pinocchio.code.write(tmp_path)[0]]
    library = compile_c(sources, tmp_path / "laws.so", flags=("-O1",))  # + the strict flags
    angle_c = ca.external(f"kinova_{law}_angles", str(library))
    pinocchio_c = ca.external(f"kinova_{law}_pin", str(library))
    controller = by_angles.controller  # the Python law (CasADi's virtual machine)
    params = controller.params
    for q, v, y_d, dy_d, ddy_d in zip(*random_states(100, seed=3), strict=True):
        configuration = kinova.configuration(q)
        expected = controller.compute(q, v, y_d, dy_d, ddy_d)
        common = (v, y_d, dy_d, ddy_d, *PORT_GAINS, params)
        by_c = np.ravel(np.array(pinocchio_c(configuration, *common)))
        by_angle_c = np.ravel(np.array(angle_c(q, *common)))
        # atan2(sin θ, cos θ) is θ to rounding (up to whole turns, which the law's cos,
        # sin and wrapped error do not see); the rest is the same expression. Measured,
        # relative to the torque: 4e-16 against the angle-port C; against Python 1.8e-14
        # for fl (C has the closed form RNEA(q, v, w), Python the Lie form) and 4e-16 for
        # ctc. 1e-12 is the bar.
        assert np.max(np.abs(by_c - by_angle_c)) <= 1e-12 * scale(expected)
        assert np.max(np.abs(by_c - expected)) <= 1e-12 * scale(expected)


def test_a_pair_off_the_unit_circle_reads_as_its_angle(kinova):
    # Decision (documented in the header): a (cos, sin) pair is read as its angle
    # atan2(sin, cos); a pair of length r > 0 counts by its direction, (0, 0) reads as
    # angle 0. No NaN from any finite q. (Measured: within 5e-17 relative for lengths
    # 1e-6 … 1e6: atan2 sees only the ratio.)
    law = law_function(kinova, "fl", configuration="pinocchio")
    params = generate_law(kinova, "fl").controller.params
    q, v, y_d, dy_d, ddy_d = (state[0] for state in random_states(1, seed=8))
    common = (v, y_d, dy_d, ddy_d, *PORT_GAINS, params)
    unit = kinova.configuration(q)
    expected = np.ravel(np.array(law(unit, *common)))
    continuous = [0, 1, 4, 5, 7, 8]  # the (cos, sin) entries of joints 1, 4 and 6
    for length in (1e-6, 0.5, 2.0, 1e6):
        scaled = unit.copy()
        scaled[continuous] *= length
        got = np.ravel(np.array(law(scaled, *common)))
        assert np.max(np.abs(got - expected)) <= 1e-12 * scale(expected), length
    origin = unit.copy()
    origin[continuous] = 0.0
    at_zero = q.copy()
    at_zero[[0, 3, 5]] = 0.0
    got = np.ravel(np.array(law(origin, *common)))
    assert np.all(np.isfinite(got))
    np.testing.assert_allclose(
        got, np.ravel(np.array(law(kinova.configuration(at_zero), *common))), rtol=0, atol=1e-12
    )


def test_the_example_reads_pinocchio_configurations(kinova, tmp_path: Path):
    # law_config.h defines FBL_NCONFIG = 9: each input line is q[9] v[6] y_d[6] dy_d[6]
    # ddy_d[6]; the example's torques are the Python law's (%.17g round-trips doubles).
    source, _ = export_law(kinova, "fl", tmp_path, example=True, configuration="pinocchio")
    config = (tmp_path / "law_config.h").read_text()
    assert "#define FBL_NCONFIG 9" in config and "#define FBL_NQ 6" in config
    executable = compile_c(
        [tmp_path / "example_main.c", source], tmp_path / "example", shared=False, flags=("-O2",)
    )
    angles, *rest = random_states(50, seed=4)
    rows = np.column_stack([np.array([kinova.configuration(q) for q in angles]), *rest])
    printed = example_torques(executable, rows, tmp_path)
    controller = generate_law(kinova, "fl").controller  # default gains, as the example's
    for tau, state in zip(printed, zip(angles, *rest, strict=True), strict=True):
        expected = controller.compute(*state)
        assert np.max(np.abs(tau - expected)) <= 1e-12 * scale(expected)
    short = subprocess.run(  # a line of angles (6 + 6 + 18 numbers) is refused
        [str(executable), "-", "0"], input=" ".join(["0"] * 30) + "\n", capture_output=True,
        text=True, timeout=60,
    )  # fmt: skip
    assert short.returncode == 1 and "expected 33 numbers" in short.stderr


def test_the_firmware_takes_the_configuration_width(kinova):
    single = generate_law(kinova, "fl", configuration="pinocchio", precision="single")
    rows = np.zeros((2, 9 + 4 * 6))
    text = firmware_states(single, rows)
    assert "#define FBL_NIN 33" in text and "sample + 9" in text  # v follows q's 9 numbers
    with pytest.raises(fp.InvalidArgument, match="33 numbers per row"):
        firmware_states(single, np.zeros((2, 30)))


def test_cli_flag_and_an_arm_without_continuous_joints(kinova, tmp_path: Path, capsys):
    argv = ["codegen", "--robot", "kinova", "--law", "fl", "--out", str(tmp_path)]
    assert main([*argv, "--configuration", "pinocchio", "--build"]) == 0
    assert "compiled kinova_fl.c with" in capsys.readouterr().out
    assert "q            double[9]" in (tmp_path / "kinova_fl.h").read_text()
    with pytest.raises(SystemExit) as exit_info:  # argparse: the choices are listed
        main([*argv, "--configuration", "cos-sin"])
    assert exit_info.value.code == 2
    assert "invalid choice: 'cos-sin'" in capsys.readouterr().err
    # UR5 has no continuous joint: Pinocchio's configuration is the angles, nq = nv = 6
    ur5 = fp.load_robot("ur5", geometry=False)
    plain = generate_law(ur5, "ctc").function
    pinocchio = generate_law(ur5, "ctc", configuration="pinocchio")
    assert pinocchio.configuration_size == 6
    assert "q is Pinocchio's configuration, nq = 6 entries" in pinocchio.code.header
    rng = np.random.default_rng(1)
    inputs = [rng.uniform(-2.0, 2.0, plain.nnz_in(i)) for i in range(plain.n_in())]
    np.testing.assert_array_equal(
        np.array(pinocchio.function(*inputs)), np.array(plain(*inputs))
    )  # the same expression: atan2 is used only for continuous joints


def test_bad_configuration_is_refused(kinova):
    assert CONFIGURATIONS == ("angles", "pinocchio")
    for bad in ("cos-sin", "Pinocchio", None, 9):
        with pytest.raises(fp.InvalidArgument, match="configuration must be one of"):
            generate_law(kinova, "fl", configuration=bad)  # type: ignore[arg-type]
        with pytest.raises(fp.InvalidArgument, match="configuration must be one of"):
            law_function(kinova, "ctc", configuration=bad)  # type: ignore[arg-type]
    x = ca.SX.sym("x", 6)
    with pytest.raises(fp.InvalidArgument, match="needs a port 'q' of 6 joint angles"):
        pinocchio_configuration_port(ca.Function("f", [x], [x], ["x"], ["y"]), kinova)
    already = law_function(kinova, "ctc", configuration="pinocchio")
    with pytest.raises(fp.InvalidArgument, match="needs a port 'q' of 6 joint angles"):
        pinocchio_configuration_port(already, kinova)  # its q has 9 entries already
