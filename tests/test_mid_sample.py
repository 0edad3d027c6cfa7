"""The mid-sample option (``sampling="mid-sample"``, fbl_pin.MidSamplePrediction).

The law is evaluated at the state and reference predicted half a sample ahead, with the
controller's own model, which cancels the zero-order hold's first-order error
(controllers/mid_sample.py). The catalogue test (tests/test_catalogue.py) checks it on the
24 arms of example-robot-data and its second order in dt on the SO-100; here: what it
computes, a continuous joint through ±π, a model that differs from the plant, its CasADi
form in the Python loop and in the compiled engine, the command line, and bad input.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

import fbl_pin as fp
from example_program import example_torques
from fbl_pin.cli import main
from fbl_pin.codegen import compile_c, export_law, generate_law
from fbl_pin.controllers import SAMPLINGS
from fbl_pin.controllers.mid_sample import MidSamplePrediction
from references import WrappedReference

OMEGA = 20.0


@pytest.fixture(scope="module")
def two_link() -> fp.Robot:
    return fp.load_robot("two_link")


def max_error(run: fp.Results) -> float:
    return float(np.max(run.metrics.max_abs_error))


class Recorder(fp.Controller):
    """A law that records what it is asked at and returns a fixed torque [N m]."""

    def __init__(self, nq: int, tau: np.ndarray):
        self.nq = self.output_dimension = nq
        self.tau, self.calls = tau, []

    def compute(self, q, v, y_desired, dy_desired, ddy_desired):  # type: ignore[no-untyped-def]
        self.calls.append([np.array(x) for x in (q, v, y_desired, dy_desired, ddy_desired)])
        return self.tau.copy()


def test_the_law_is_asked_at_the_predicted_mid_sample_state_and_reference(two_link):
    # Two samples of a recording law: the first predicts with zero acceleration and no jerk
    # (nothing held yet), the second with the model's ABA under the first torque and the
    # backward difference of the reference acceleration. The same formulas evaluated
    # here: equal to rounding.
    dt, h = 1e-3, 5e-4
    tau = np.array([3.0, -1.0])
    inner = Recorder(2, tau)
    law = MidSamplePrediction(inner, two_link, dt)
    q, v = np.array([0.3, -0.2]), np.array([0.5, 1.5])
    y, dy, ddy = np.array([0.1, 0.2]), np.array([0.3, -0.4]), np.array([2.0, -1.0])
    law.compute(q, v, y, dy, ddy)
    expected = [q + h * v, v, y + h * dy + h * h / 2 * ddy, dy + h * ddy, ddy]
    for got, want in zip(inner.calls[0], expected, strict=True):
        np.testing.assert_allclose(got, want, rtol=0, atol=1e-15)
    ddy_next = ddy + np.array([0.01, 0.03])  # a jerk of (10, 30) rad/s³
    law.compute(q, v, y, dy, ddy_next)
    a = two_link.forward_dynamics(q, v, tau)
    jerk = (ddy_next - ddy) / dt
    expected = [
        q + h * v + h * h / 2 * a,
        v + h * a,
        y + h * dy + h * h / 2 * ddy_next + h**3 / 6 * jerk,
        dy + h * ddy_next + h * h / 2 * jerk,
        ddy_next + h * jerk,
    ]
    for got, want in zip(inner.calls[1], expected, strict=True):
        np.testing.assert_allclose(got, want, rtol=0, atol=1e-13)
    # reset forgets the previous sample: the next call predicts as the first did
    law.reset()
    law.compute(q, v, y, dy, ddy)
    for got, want in zip(inner.calls[2], inner.calls[0], strict=True):
        np.testing.assert_array_equal(got, want)


def test_mid_sample_tracks_better_and_repeats_itself(two_link):
    # Two-link CTC on the CLI's default reference (quintic, ω_n = 10): the hold's
    # first-order error is gone, what is left is second order. Measured 3.5e-4 rad plain,
    # 5.2e-6 mid-sample at 1 ms (68x); at least 20x is what cancelling the first order
    # must give at dt·ω_n = 0.01. A second run is bit-identical (reset clears the history).
    gains = fp.Gains.from_natural_frequency(2, 10.0)
    reference = fp.Quintic(np.zeros(2), np.array([1.0, 1.0]), 1.0)
    plain = fp.simulate(two_link, fp.make_controller("ctc", two_link, gains), reference)
    mid = fp.make_controller("ctc", two_link, gains, sampling="mid-sample")
    first, second = (fp.simulate(two_link, mid, reference) for _ in range(2))
    assert max_error(first) <= max_error(plain) / 20
    np.testing.assert_array_equal(first.q, second.q)
    assert first.info["controller"] == "ctc-mid-sample"


def test_a_continuous_joint_through_pi_and_a_wrong_model():
    # kinova with its reference given wrapped to (−π, π] (2π jumps): positions are never
    # differenced, so the run equals that of the smooth reference to rounding, and it
    # keeps the catalogue's bar (3e-4 rad; measured 1.0e-6, 3.9e-5 under the plain hold).
    robot = fp.load_robot("kinova", geometry=False)
    start = np.array([3.0, 0.5, 0.5, -3.0, 0.5, 3.0])
    smooth = fp.Quintic(start, start + np.array([0.3, 0.3, 0.3, -0.3, 0.3, 0.3]), 1.0)
    gains = fp.Gains.from_natural_frequency(6, OMEGA)
    law = fp.make_controller("ctc", robot, gains, sampling="mid-sample")
    wrapped = fp.simulate(robot, law, WrappedReference(robot, smooth), q0=start)
    unwrapped = fp.simulate(robot, law, smooth, q0=start)
    np.testing.assert_allclose(wrapped.q, unwrapped.q, atol=1e-9)
    assert max_error(wrapped) <= 3e-4
    # A model 20 % light on every body: the prediction uses it (never the plant), so the
    # error is the model error's (measured 2.94e-2 rad plain, 2.99e-2 mid-sample): the
    # prediction under a wrong model is off by O(dt) times the model error, which adds
    # 2 % here; 5 % is the margin.
    light = robot.with_masses(0.8 * robot.masses)
    plain = fp.simulate(robot, fp.make_controller("ctc", light, gains), smooth, q0=start)
    mid = fp.make_controller("ctc", light, gains, sampling="mid-sample")
    assert max_error(fp.simulate(robot, mid, smooth, q0=start)) <= 1.05 * max_error(plain)


def test_cli_simulate_takes_the_option(capsys):
    def worst(argv: list[str]) -> float:
        assert main(["simulate", "--duration", "1", *argv]) == 0
        out = capsys.readouterr().out
        rows = [line.split() for line in out.splitlines() if line.startswith("joint")]
        return max(abs(float(row[1])) for row in rows)

    plain, mid = worst([]), worst(["--sampling", "mid-sample"])
    assert mid <= plain / 20  # as the Python test above: the CLI builds the same law
    # the compiled engine runs the option's CasADi form: the same run to rounding
    assert worst(["--sampling", "mid-sample", "--engine", "compiled"]) == pytest.approx(
        mid, rel=1e-9, abs=1e-12
    )
    assert main(["simulate", "--sampling", "mid-sample", "--evaluation", "continuous"]) != 0
    assert "cannot be combined with --evaluation continuous" in capsys.readouterr().err


@pytest.mark.parametrize("law", ["ctc", "fl"])
def test_the_casadi_form_and_the_compiled_loop_equal_the_python_form(law):
    # The option's stateful CasADi Function (state: the previous torque, reference
    # acceleration and a started flag) in the Python loop and in the compiled engine
    # (generated C of the plant's RK4 step and of the law), on kinova through ±π, against
    # the Python form: the same arithmetic in another order (measured 1e-16 rad on q,
    # 3e-14 N m on tau).
    robot = fp.load_robot("kinova", geometry=False)
    start = np.array([3.0, 0.5, 0.5, -3.0, 0.5, 3.0])
    reference = WrappedReference(robot, fp.Quintic(start, start + 0.3, 1.0))
    gains = fp.Gains.from_natural_frequency(6, OMEGA)
    mid = fp.make_controller(law, robot, gains, compiled=False, sampling="mid-sample")
    form = mid.symbolic()
    assert isinstance(form, fp.StatefulLaw) and form.sample_time == 1e-3
    python = fp.simulate(robot, mid, reference, q0=start)
    symbolic = fp.simulate(robot, form, reference, q0=start)
    compiled = fp.simulate_compiled(robot, mid, reference, q0=start)
    for run in (symbolic, compiled):
        assert np.max(np.abs(run.q - python.q)) <= 1e-12
        assert np.max(np.abs(run.tau - python.tau)) <= 1e-9
    assert compiled.info["controller"] == f"{law}-mid-sample"
    assert max_error(compiled) <= 3e-4


def test_bad_input_is_refused_with_the_library_errors(two_link):
    gains = fp.Gains.from_natural_frequency(2, OMEGA)
    assert SAMPLINGS == ("zoh", "mid-sample")
    for bad in ("foh", "MID-SAMPLE", 3, None):
        with pytest.raises(fp.InvalidArgument, match="sampling must be one of"):
            fp.make_controller("ctc", two_link, sampling=bad)  # type: ignore[arg-type]
    ctc = fp.ComputedTorque(two_link, gains)
    with pytest.raises(fp.InvalidArgument, match=r"law must be a fbl_pin\.Controller"):
        MidSamplePrediction("ctc", two_link, 1e-3)  # type: ignore[arg-type]
    with pytest.raises(fp.InvalidArgument, match=r"robot must be a fbl_pin\.Robot"):
        MidSamplePrediction(ctc, "two_link", 1e-3)  # type: ignore[arg-type]
    kinova = fp.load_robot("kinova", geometry=False)
    with pytest.raises(fp.InvalidArgument, match="has 6 joints but controller 'ctc' drives 2"):
        MidSamplePrediction(ctc, kinova, 1e-3)
    for dt in (0.0, -1e-3, float("nan")):
        with pytest.raises(fp.InvalidArgument, match="dt"):
            MidSamplePrediction(ctc, two_link, dt)
    mid = MidSamplePrediction(ctc, two_link, 1e-3)
    with pytest.raises(fp.InvalidArgument, match="already evaluated mid-sample"):
        MidSamplePrediction(mid, two_link, 1e-3)
    adaptive = fp.make_controller("adaptive", two_link, dt=2e-3)
    with pytest.raises(fp.InvalidArgument, match=r"built for dt = 0\.002 s"):
        MidSamplePrediction(adaptive, two_link, 1e-3)
    # the simulator refuses another dt and continuous evaluation (it carries sample_time)
    reference = fp.Quintic(np.zeros(2), np.ones(2), 0.1)
    with pytest.raises(fp.InvalidArgument, match="dt"):
        fp.simulate(two_link, mid, reference, dt=5e-4)
    with pytest.raises(fp.InvalidArgument, match="evaluation='sampled'"):
        fp.simulate(two_link, mid, reference, evaluation="continuous")
    # the CasADi form needs a stateless wrapped law with a CasADi form
    with pytest.raises(fp.InvalidArgument, match="keeps a state of its own"):
        MidSamplePrediction(fp.make_controller("adaptive", two_link), two_link, 1e-3).symbolic()
    pd_mid = fp.make_controller("pd", two_link, sampling="mid-sample")
    # PD's CasADi form has no params: the state is still τ_prev, ÿ_d,prev and the flag
    assert pd_mid.symbolic().state_size == 2 + 2 + 1


def test_a_law_that_learns_from_its_samples_is_refused_and_versions_follow_the_law(two_link):
    # nctc-online identifies its correction from the states it is given: mid-sample it
    # would learn from predicted states, so it is refused. A wrapped network law's version
    # is the network's, so retraining it rebuilds the compiled form.
    network, _ = fp.train_nctc(two_link, samples=300, iterations=2, seed=0)
    online = fp.OnlineNeuralComputedTorque(network, dt=1e-3)
    with pytest.raises(fp.InvalidArgument, match="learns from the states it is given"):
        MidSamplePrediction(online, two_link, 1e-3)
    nctc = fp.NeuralComputedTorque(network)
    mid = MidSamplePrediction(nctc, two_link, 1e-3)
    before = mid.symbolic_version()
    assert before == nctc.symbolic_version() is not None
    network.subnetworks[0].set_parameters(network.subnetworks[0].parameters * 1.01)
    assert mid.symbolic_version() != before


@pytest.mark.parametrize("configuration", ["angles", "pinocchio"])
def test_generated_c_of_the_option_carries_its_state_and_equals_python(
    tmp_path: Path, configuration: str, capsys: pytest.CaptureFixture[str]
):
    # The C example of a mid-sample FL (stateful: law_config.h carries the state from line
    # to line) replays a Python run of the same option sample by sample, on kinova (its q
    # as angles or as Pinocchio's configuration); its torques are the run's. C has the
    # closed form RNEA(q, v, w), Python the Lie form: rounding (measured 3e-15 relative).
    robot = fp.load_robot("kinova", geometry=False)
    mid = fp.make_controller("fl", robot, compiled=False, sampling="mid-sample")
    run = fp.simulate(robot, mid, fp.Quintic(np.zeros(6), np.full(6, 0.3), 0.1))
    source, header = export_law(
        robot, "fl", tmp_path, example=True, sampling="mid-sample", configuration=configuration
    )
    text = header.read_text()
    assert "Sampling: mid-sample" in text and "13 numbers" in text  # τ, ÿ_d and the flag
    executable = compile_c(
        [tmp_path / "example_main.c", source], tmp_path / "example", shared=False, flags=("-O2",)
    )
    positions = run.q if configuration == "angles" else [robot.configuration(q) for q in run.q]
    rows = np.column_stack([positions, run.v, run.y_desired, run.dy_desired, run.ddy_desired])
    tau = example_torques(executable, rows, tmp_path)
    assert tau.shape == run.tau.shape
    assert np.max(np.abs(tau - run.tau)) <= 1e-12 * (1.0 + np.max(np.abs(run.tau)))
    # and the CLI generates the same law
    assert main(["codegen", "--robot", "kinova", "--law", "fl", "--sampling", "mid-sample",
                 "--dt", "1e-3", "--out", str(tmp_path / "cli"),
                 "--name", "kinova_fl"]) == 0  # fmt: skip
    # the state is for one sample time: without --dt the CLI refuses, naming it
    assert main(["codegen", "--robot", "kinova", "--law", "fl", "--sampling", "mid-sample",
                 "--out", str(tmp_path / "nodt")]) == 2  # fmt: skip
    assert "give --dt SECONDS" in capsys.readouterr().err
    assert not (tmp_path / "nodt").exists()
    assert "Sampling: mid-sample" in (tmp_path / "cli" / "kinova_fl.h").read_text()
    with pytest.raises(fp.InvalidArgument, match="dt"):
        generate_law(robot, "fl", sampling="mid-sample", dt=0.0)
    with pytest.raises(fp.InvalidArgument, match="keeps a state of its own"):
        generate_law(robot, "nn-adaptive", sampling="mid-sample")


def test_a_task_space_law_gains_as_much():
    # The prediction is in joint space and the reference extrapolation works on any vector
    # output: UR5's tool position (operational-space fl-task with a posture task) on a
    # 5-cm quintic in 1 s, ω_n = 20. Measured 4.1e-6 m plain, 1.3e-7 m mid-sample (32x);
    # at least 10x is what removing the first-order term must give at ω_n·dt = 0.02.
    robot = fp.load_robot("ur5", geometry=False)
    q0 = np.array([0.3, -1.2, 1.5, -1.0, -1.5, 0.2])
    errors = {}
    for sampling in SAMPLINGS:
        law = fp.make_controller(
            "fl-task", robot, fp.Gains.from_natural_frequency(3, OMEGA), output="position",
            posture=q0, sampling=sampling,
        )  # fmt: skip
        start = law.output(q0)
        reference = fp.Quintic(start, start + np.array([0.05, 0.05, -0.05]), 1.0)
        errors[sampling] = max_error(fp.simulate(robot, law, reference, q0=q0))
    assert errors["mid-sample"] <= errors["zoh"] / 10
