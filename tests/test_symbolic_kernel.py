"""The compiled symbolic-dynamics kernel against numeric Pinocchio and finite differences.

Three sources are compared: the kernel's Functions (Pinocchio on casadi::SX), numeric
Pinocchio (double) and central finite differences, plus residuals that tie the Functions
together (M a + h - tau = 0, Minv M = I).
"""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import casadi
import example_robot_data as erd
import numpy as np
import pinocchio as pin
import pytest

from fbl_pin.exceptions import InvalidArgument, InvalidRobot, KernelError
from fbl_pin.symbolic import (
    FUNCTION_NAMES,
    SymbolicDynamics,
    build_kernel,
    dynamic_parameters,
    find_toolchain,
    run_kernel,
    symbolic_dynamics,
)

pytestmark = pytest.mark.kernel

TWO_LINK_URDF = Path(__file__).resolve().parents[1] / "urdf" / "two_link.urdf"
ROBOTS = ("two_link", "ur5", "panda")
N_STATES = 100

# Both sides evaluate the same Pinocchio algorithm in double precision, in a different
# operation order (casadi's expression graph after common-subexpression elimination vs
# Pinocchio's compiled code; the symbolic inertia is rebuilt from m, m c, I_o). Their
# difference is rounding, ~1e-15 of the largest magnitude involved; 1e-10 of
# max(1, largest entry) leaves ample room for cancellation (M⁻¹ of the panda, whose
# 15 g fingers give entries of order 1e2-1e3, is the largest case).
TOLERANCE = 1e-10


def _load(name: str) -> pin.Model:
    if name == "two_link":
        return pin.buildModelFromUrdf(str(TWO_LINK_URDF))
    return erd.load(name).model


@pytest.fixture(scope="session")
def models() -> dict[str, pin.Model]:
    return {name: _load(name) for name in (*ROBOTS, "double_pendulum")}


@pytest.fixture(scope="session")
def dynamics(models: dict[str, pin.Model]) -> dict[str, SymbolicDynamics]:
    # The first call of a fresh installation compiles the kernel (minutes); later calls
    # only run it (tens of milliseconds per robot).
    return {name: symbolic_dynamics(model) for name, model in models.items()}


def _states(model: pin.Model, count: int, seed: int) -> list[tuple[np.ndarray, ...]]:
    rng = np.random.default_rng(seed)
    n = model.nv
    return [
        (
            rng.uniform(-np.pi, np.pi, n),
            rng.uniform(-2.0, 2.0, n),
            rng.uniform(-5.0, 5.0, n),
            rng.uniform(-20.0, 20.0, n),
        )
        for _ in range(count)
    ]


def _close(symbolic: casadi.DM, numeric: np.ndarray, tolerance: float = TOLERANCE) -> None:
    symbolic = np.asarray(symbolic, dtype=float).reshape(np.shape(numeric))
    scale = max(1.0, float(np.max(np.abs(numeric))))
    np.testing.assert_allclose(symbolic, numeric, rtol=0.0, atol=tolerance * scale)


def _modified(model: pin.Model) -> pin.Model:
    """A heavier copy: every mass and inertia x1.3, plus a 1.5 kg payload off the last body."""
    heavy = pin.Model(model)
    for i in range(1, heavy.njoints):
        inertia = heavy.inertias[i]
        heavy.inertias[i] = pin.Inertia(
            1.3 * inertia.mass, inertia.lever.copy(), 1.3 * inertia.inertia
        )
    payload = pin.Inertia(1.5, np.array([0.02, -0.01, 0.05]), np.diag([2e-3, 3e-3, 1e-3]))
    heavy.inertias[heavy.njoints - 1] = heavy.inertias[heavy.njoints - 1] + payload
    return heavy


def _check_against_pinocchio(
    sym: SymbolicDynamics, model: pin.Model, params: np.ndarray, seed: int
) -> None:
    data = model.createData()
    for q, v, a, tau in _states(model, N_STATES, seed):
        _close(sym.rnea(q, v, a, params), pin.rnea(model, data, q, v, a))
        _close(sym.nle(q, v, params), pin.nonLinearEffects(model, data, q, v))
        _close(sym.gravity(q, params), pin.computeGeneralizedGravity(model, data, q))
        _close(sym.crba(q, params), pin.crba(model, data, q))  # binding returns it symmetric
        _close(sym.aba(q, v, tau, params), pin.aba(model, data, q, v, tau))
        minv = pin.computeMinverse(model, data, q)
        minv = np.triu(minv) + np.triu(minv, 1).T  # only the upper triangle is guaranteed
        _close(sym.minv(q, params), minv)


def test_kernel_writes_every_function(dynamics: dict[str, SymbolicDynamics]) -> None:
    sym = dynamics["ur5"]
    for function, name in zip(
        (
            sym.rnea,
            sym.nle,
            sym.gravity,
            sym.crba,
            sym.aba,
            sym.minv,
            sym.frame_positions,
            sym.frame_placements,
        ),
        FUNCTION_NAMES,
        strict=True,
    ):
        assert function.name() == name
    assert sym.rnea.name_in() == ["q", "v", "a", "params"]
    assert sym.rnea.name_out() == ["tau"]
    assert sym.aba.name_in() == ["q", "v", "tau", "params"]
    assert sym.crba.name_out() == ["M"]
    assert sym.minv.name_out() == ["Minv"]
    assert sym.params.shape == (10 * 6,)


def test_dynamic_parameters_layout(models: dict[str, pin.Model]) -> None:
    model = models["two_link"]
    params = dynamic_parameters(model)
    assert params.shape == (10 * (model.njoints - 1),)
    # Point mass 2 kg at x = 1 m of link 1: m, m c, and I about the joint origin = m |c|^2.
    np.testing.assert_allclose(params[:10], [2, 2, 0, 0, 0, 0, 2, 0, 0, 2])
    for i in range(1, model.njoints):
        block = params[10 * (i - 1) : 10 * i]
        np.testing.assert_array_equal(block, model.inertias[i].toDynamicParameters())


@pytest.mark.parametrize("name", ROBOTS)
def test_matches_numeric_pinocchio(
    name: str, models: dict[str, pin.Model], dynamics: dict[str, SymbolicDynamics]
) -> None:
    _check_against_pinocchio(dynamics[name], models[name], dynamics[name].params, seed=1)


@pytest.mark.parametrize("name", ROBOTS)
def test_modified_params_match_modified_model(
    name: str, models: dict[str, pin.Model], dynamics: dict[str, SymbolicDynamics]
) -> None:
    # One set of Functions serves the plant and any estimate: feed the other parameters.
    heavy = _modified(models[name])
    params = dynamic_parameters(heavy)
    assert not np.allclose(params, dynamics[name].params)
    _check_against_pinocchio(dynamics[name], heavy, params, seed=2)


def test_zero_mass_body_gives_finite_values(
    models: dict[str, pin.Model], dynamics: dict[str, SymbolicDynamics]
) -> None:
    # A body with m = 0 must not turn the Functions into 0/0 (the kernel guards c = mc/m).
    model = pin.Model(models["two_link"])
    model.inertias[2] = pin.Inertia.Zero()
    params = dynamic_parameters(model)
    data = model.createData()
    q, v, a, _ = _states(model, 1, seed=3)[0]
    _close(dynamics["two_link"].rnea(q, v, a, params), pin.rnea(model, data, q, v, a))


@pytest.mark.parametrize("name", ROBOTS)
def test_jacobians_match_finite_differences(
    name: str, models: dict[str, pin.Model], dynamics: dict[str, SymbolicDynamics]
) -> None:
    model, sym = models[name], dynamics[name]
    data = model.createData()
    n = model.nv
    q_s, v_s, u_s = (casadi.SX.sym(s, n) for s in ("q", "v", "u"))
    p = sym.params
    aba_out = sym.aba(q_s, v_s, u_s, p)
    rnea_out = sym.rnea(q_s, v_s, u_s, p)
    jac = casadi.Function(
        "jacobians",
        [q_s, v_s, u_s],
        [
            casadi.jacobian(aba_out, q_s),
            casadi.jacobian(aba_out, v_s),
            casadi.jacobian(rnea_out, q_s),
            casadi.jacobian(rnea_out, v_s),
        ],
    )
    # Central differences with step h: truncation error ~ h^2 |f'''| ~ 1e-12 and rounding
    # error ~ eps |f| / h ~ 1e-10 |f|, so 1e-6 of max(1, |J|) is a safe bound.
    h = 1e-6
    for q, v, a, tau in _states(model, 10, seed=4):
        numeric = [
            lambda q_, v_, tau=tau: pin.aba(model, data, q_, v_, tau),
            lambda q_, v_, a=a: pin.rnea(model, data, q_, v_, a),
        ]
        d_aba_dq, d_aba_dv, _, _ = jac(q, v, tau)
        _, _, d_rnea_dq, d_rnea_dv = jac(q, v, a)
        symbolic = [(d_aba_dq, d_aba_dv), (d_rnea_dq, d_rnea_dv)]
        for f, (dq_sym, dv_sym) in zip(numeric, symbolic, strict=True):
            eye = np.eye(n)
            dq_fd = np.column_stack(
                [(f(q + h * eye[i], v) - f(q - h * eye[i], v)) / (2 * h) for i in range(n)]
            )
            dv_fd = np.column_stack(
                [(f(q, v + h * eye[i]) - f(q, v - h * eye[i])) / (2 * h) for i in range(n)]
            )
            _close(dq_sym, dq_fd, tolerance=1e-6)
            _close(dv_sym, dv_fd, tolerance=1e-6)


@pytest.mark.parametrize("name", ROBOTS)
def test_residual_of_equations_of_motion(
    name: str, models: dict[str, pin.Model], dynamics: dict[str, SymbolicDynamics]
) -> None:
    model, sym = models[name], dynamics[name]
    p = sym.params
    for q, v, _, tau in _states(model, N_STATES, seed=5):
        a = np.asarray(sym.aba(q, v, tau, p)).ravel()
        mass = np.asarray(sym.crba(q, p))
        h = np.asarray(sym.nle(q, v, p)).ravel()
        residual = mass @ a + h - tau
        scale = max(1.0, np.max(np.abs(tau)), np.max(np.abs(h)))
        assert np.max(np.abs(residual)) <= TOLERANCE * scale
        np.testing.assert_allclose(mass, mass.T, rtol=0, atol=0)
        _close(np.asarray(sym.minv(q, p)) @ mass, np.eye(model.nv))


@pytest.mark.parametrize("name", (*ROBOTS, "double_pendulum"))
def test_frame_positions_match_pinocchio(
    name: str, models: dict[str, pin.Model], dynamics: dict[str, SymbolicDynamics]
) -> None:
    model, sym = models[name], dynamics[name]
    data = model.createData()
    assert sym.frame_names == tuple(frame.name for frame in model.frames)
    for q, _, _, _ in _states(model, 20, seed=6):
        pin.forwardKinematics(model, data, q)
        pin.updateFramePlacements(model, data)
        expected = np.column_stack([placement.translation for placement in data.oMf])
        _close(sym.frame_positions(q), expected)
        last = model.frames[model.nframes - 1].name
        index = model.getFrameId(last)
        _close(sym.frame_position(last)(q), data.oMf[index].translation)


def test_frame_position_is_usable_symbolically(dynamics: dict[str, SymbolicDynamics]) -> None:
    sym = dynamics["two_link"]
    q = casadi.SX.sym("q", 2)
    tip = sym.frame_position("tip")(q)
    assert tip.shape == (3, 1)
    # Tip of the stretched arm at q = 0: (l1 + l2, 0, 0) = (2.5, 0, 0) m.
    np.testing.assert_allclose(
        np.asarray(casadi.Function("tip", [q], [tip])([0.0, 0.0])).ravel(), [2.5, 0.0, 0.0]
    )


def test_repeated_calls_are_cached(models: dict[str, pin.Model]) -> None:
    model = models["ur5"]
    assert symbolic_dynamics(model) is symbolic_dynamics(pin.Model(model))
    sym = symbolic_dynamics(model)
    assert sym.frame_position("tool0") is sym.frame_position("tool0")


def test_unknown_frame_lists_valid_names(dynamics: dict[str, SymbolicDynamics]) -> None:
    with pytest.raises(InvalidArgument, match=r"unknown frame .nope.*tip"):
        dynamics["two_link"].frame_position("nope")


def test_free_flyer_model_is_rejected() -> None:
    model = pin.buildModelFromUrdf(str(TWO_LINK_URDF), pin.JointModelFreeFlyer())
    with pytest.raises(InvalidRobot, match=r"JointModelFreeFlyer \(nq = 7, nv = 6\)"):
        symbolic_dynamics(model)


def test_not_a_model_is_rejected() -> None:
    with pytest.raises(InvalidArgument, match=r"pinocchio\.Model"):
        symbolic_dynamics("ur5")  # type: ignore[arg-type]
    with pytest.raises(InvalidArgument, match=r"pinocchio\.Model"):
        dynamic_parameters(None)  # type: ignore[arg-type]


def test_failing_compiler_raises_kernel_error_with_its_output(tmp_path: Path) -> None:
    with pytest.raises(KernelError, match="unrecognized command-line option") as info:
        build_kernel(force=True, cache_dir=tmp_path, compiler="c++ --no-such-flag-for-fbl")
    assert "--no-such-flag-for-fbl" in str(info.value)
    assert not any(path.name.endswith("fbl_pin_kernel") for path in tmp_path.rglob("*"))
    assert list(tmp_path.glob("*-failed.log"))  # the full output is kept for the user


def test_compiler_false_raises_kernel_error(tmp_path: Path) -> None:
    with pytest.raises(KernelError, match="compiling"):
        build_kernel(cache_dir=tmp_path, compiler="false")


def test_missing_compiler_raises_kernel_error(tmp_path: Path) -> None:
    with pytest.raises(KernelError, match="cannot be run"):
        build_kernel(cache_dir=tmp_path, compiler="/nonexistent/fbl-c++")


def test_toolchain_matches_installed_wheels() -> None:
    toolchain = find_toolchain()
    assert toolchain.pin_version == pin.__version__
    assert toolchain.casadi_version == casadi.__version__
    assert all(path.is_dir() for path in toolchain.include_dirs + toolchain.library_dirs)


FAKE_COMPILER = """#!/bin/sh
# Stands in for c++: answers --version, logs every other call, creates the -o target.
if [ "$1" = "--version" ]; then echo "fake-c++ 1.0"; exit 0; fi
echo "$@" >> "{log}"
sleep 0.2
while [ $# -gt 0 ]; do
  if [ "$1" = "-o" ]; then printf '#!/bin/sh\\n' > "$2"; chmod +x "$2"; fi
  shift
done
"""


def _fake_compiler(tmp_path: Path) -> tuple[Path, Path]:
    log = tmp_path / "calls.log"
    script = tmp_path / "fake-c++"
    script.write_text(FAKE_COMPILER.format(log=log))
    script.chmod(0o755)
    return script, log


def test_parallel_builds_compile_once(tmp_path: Path) -> None:
    script, log = _fake_compiler(tmp_path)
    cache = tmp_path / "cache"
    code = (
        "from pathlib import Path; from fbl_pin.symbolic import build_kernel; "
        f"print(build_kernel(cache_dir=Path({str(cache)!r}), compiler={str(script)!r}))"
    )
    processes = [
        subprocess.Popen([sys.executable, "-c", code], stdout=subprocess.PIPE, text=True)
        for _ in range(2)
    ]
    outputs = [process.communicate(timeout=120)[0].strip() for process in processes]
    assert all(process.returncode == 0 for process in processes)
    assert outputs[0] == outputs[1]
    assert Path(outputs[0]).is_file()
    calls = log.read_text().splitlines()
    assert len(calls) == 7  # six translation units and one link, by one process only
    assert (Path(outputs[0]).parent / "manifest.json").is_file()
    # A forced rebuild replaces the entry in place.
    assert build_kernel(force=True, cache_dir=cache, compiler=str(script)) == Path(outputs[0])
    assert len(log.read_text().splitlines()) == 14
    assert not [path for path in cache.iterdir() if path.name.startswith(".")]


def test_stale_kernel_gives_actionable_message(
    tmp_path: Path, models: dict[str, pin.Model]
) -> None:
    stale = tmp_path / "fbl_pin_kernel"
    stale.write_text("#!/bin/sh\necho 'pinocchio 0.0.1 casadi 0.0.1'\n")
    stale.chmod(0o755)
    with pytest.raises(KernelError, match=r"was built for .*build_kernel\(force=True\)"):
        run_kernel(models["two_link"], stale)


def test_frame_names_are_sanitized_for_casadi(models: dict[str, pin.Model]) -> None:
    model = pin.Model(models["two_link"])
    tip = model.getFrameId("tip")
    frame = pin.Frame(
        "tool-0 x", model.frames[tip].parentJoint, tip, pin.SE3.Identity(), pin.FrameType.OP_FRAME
    )
    model.addFrame(frame)
    position = symbolic_dynamics(model).frame_position("tool-0 x")
    assert position.name() == "frame_position_tool_0_x"
    data = model.createData()
    q = np.array([0.3, -0.7])
    pin.framesForwardKinematics(model, data, q)
    _close(position(q), data.oMf[model.getFrameId("tool-0 x")].translation)
