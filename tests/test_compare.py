"""The comparison study and the unmodelled-dynamics plants: encoder, delay, geared drives.

Every tracking run is the thesis's evaluation unless stated: two-link arm, quintic
0 -> 1 rad on both joints in 2 s, 1 ms sampling with zero-order hold, K_p = 100, K_v = 20.
"""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

import fbl_pin as fp
from fbl_pin.cli import main
from fbl_pin.controllers import LAWS
from fbl_pin.studies.compare import SCENARIOS, default_controllers

RESOLUTION = 2 * math.pi / (4096 * 100)  # a 4096-count motor encoder through a 100:1 gear


def quintic(n: int = 2) -> fp.Quintic:
    return fp.Quintic(np.zeros(n), np.ones(n), 2.0)


# -- the wrappers ----------------------------------------------------------------------------
def test_encoder_reads_whole_counts_within_half_a_count_of_the_truth(two_link):
    plant = fp.QuantisedEncoder(fp.PinocchioPlant(two_link), RESOLUTION)
    results = fp.simulate(plant, fp.ComputedTorque(two_link), quintic())
    counts = results.q / RESOLUTION
    # what the loop recorded is what the controller measured: whole counts (to rounding)
    assert np.max(np.abs(counts - np.round(counts))) < 1e-6
    true_q, _ = plant.true_states()
    assert true_q.shape == results.q.shape
    assert np.max(np.abs(true_q - results.q)) <= RESOLUTION / 2 * (1 + 1e-9)
    # an encoder-only drive: the velocity is the backward difference of the counts
    np.testing.assert_allclose(results.v[1:], np.diff(results.q, axis=0) / 1e-3, atol=1e-9)
    np.testing.assert_array_equal(results.v[0], np.zeros(2))  # the known start state
    assert results.info["plant"] == "pinocchio+encoder"
    # Quantisation adds a torque noise of ~K_v M · RESOLUTION/dt; on the exact model CTC
    # stays within a few counts of its ideal 1.1e-4 rad (thesis Fig. 5.2 reads ~1e-5).
    assert np.max(np.abs(quintic().sample(results.time).position - true_q)) < 5e-4


def test_encoder_with_a_velocity_sensor_passes_the_true_velocity(two_link):
    plant = fp.QuantisedEncoder(fp.PinocchioPlant(two_link), RESOLUTION, velocity="plant")
    results = fp.simulate(plant, fp.ComputedTorque(two_link), quintic())
    np.testing.assert_array_equal(results.v, plant.true_states()[1])


def test_delay_applies_each_torque_one_sample_late(two_link):
    delayed = fp.ComputationDelay(fp.PinocchioPlant(two_link))
    results = fp.simulate(delayed, fp.ComputedTorque(two_link), quintic())
    assert results.info["plant"] == "pinocchio+delay"
    # Replaying the commanded torques one row later (the first one twice) on a plain plant
    # must give the same states, bit for bit: the delay is exactly a shift.
    plain = fp.PinocchioPlant(two_link)
    plain.reset(results.q[0], results.v[0])
    applied = np.vstack([results.tau[:1], results.tau[:-1]])
    for k in range(len(results.time) - 1):
        q, v = plain.advance(applied[k])
        np.testing.assert_array_equal(q, results.q[k + 1])
        np.testing.assert_array_equal(v, results.v[k + 1])


def test_wrappers_compose_over_mujoco(two_link):
    plant = fp.ComputationDelay(fp.QuantisedEncoder(fp.MuJoCoPlant(two_link), RESOLUTION), 2)
    assert plant.engine == "mujoco+encoder+delay"
    results = fp.simulate(plant, fp.ComputedTorque(two_link), quintic())
    true_q, _ = plant.true_states()
    assert np.max(np.abs(true_q - results.q)) <= RESOLUTION / 2 * (1 + 1e-9)
    # Two samples of delay under K_v = 20, K_p = 100 (a phase lag of ω·2 dt ≈ 0.02 rad at
    # the 10 rad/s bandwidth) only slightly degrade the ideal 1.1e-4 rad of exact CTC.
    assert 1e-4 < results.metrics.max_abs_error[1] < 2e-3


def test_geared_drive_values_come_from_the_motor_side():
    drive = fp.GearedDrive()
    assert drive.armature == pytest.approx(1e-4 * 100**2)  # J_m N² [kg m²]
    assert drive.damping == pytest.approx(1e-4 * 100**2)  # b N² [N m s/rad]
    assert drive.resolution == pytest.approx(RESOLUTION)
    assert fp.GearedDrive(encoder_counts=0).resolution is None
    values = drive.joint_values()
    assert values["armature_kg_m2"] == pytest.approx(1.0)
    assert values["frictionloss_N_m"] == drive.coulomb


def test_unmodelled_plant_builds_the_drive_dynamics_into_mujoco(two_link):
    plant = fp.unmodelled_plant(two_link)
    assert plant.engine == "mujoco+encoder+delay"
    bare = fp.unmodelled_plant(two_link, encoder=False, delay=False)
    assert isinstance(bare, fp.MuJoCoPlant)
    np.testing.assert_allclose(bare.model.dof_armature, [1.0, 1.0])
    np.testing.assert_allclose(bare.model.dof_damping, [1.0, 1.0])
    np.testing.assert_allclose(bare.model.dof_frictionloss, [0.5, 0.5])
    # MuJoCo's mass matrix carries the rotor inertia on its diagonal; Pinocchio's does not
    q = np.array([0.3, -0.7])
    np.testing.assert_allclose(bare.mass_matrix(q) - two_link.mass_matrix(q), np.eye(2), atol=1e-9)


def test_bad_wrapper_and_drive_input(two_link):
    pinocchio = fp.PinocchioPlant(two_link)
    with pytest.raises(fp.InvalidArgument, match=r"plant must be a fbl_pin\.Plant"):
        fp.QuantisedEncoder(two_link, RESOLUTION)  # type: ignore[arg-type]
    with pytest.raises(fp.InvalidArgument, match="resolution must be positive"):
        fp.QuantisedEncoder(pinocchio, [RESOLUTION, 0.0])
    with pytest.raises(fp.InvalidArgument, match="resolution"):
        fp.QuantisedEncoder(pinocchio, [RESOLUTION] * 3)
    with pytest.raises(fp.InvalidArgument, match="velocity must be"):
        fp.QuantisedEncoder(pinocchio, RESOLUTION, velocity="tacho")  # type: ignore[arg-type]
    for samples in (0, 1.5, True):
        with pytest.raises(fp.InvalidArgument, match="samples must be a positive integer"):
            fp.ComputationDelay(pinocchio, samples)  # type: ignore[arg-type]
    with pytest.raises(fp.InvalidArgument, match="evaluation='sampled'"):
        fp.simulate(
            fp.ComputationDelay(pinocchio),
            fp.ComputedTorque(two_link),
            quintic(),
            evaluation="continuous",
        )
    with pytest.raises(fp.InvalidArgument, match="has not run yet"):
        fp.ComputationDelay(pinocchio).true_states()
    with pytest.raises(fp.InvalidArgument, match="gear_ratio must be >= 1"):
        fp.GearedDrive(gear_ratio=0.5)
    with pytest.raises(fp.InvalidArgument, match="coulomb"):
        fp.GearedDrive(coulomb=-1.0)
    with pytest.raises(fp.InvalidArgument, match="encoder_counts must be"):
        fp.GearedDrive(encoder_counts=-4)
    with pytest.raises(fp.InvalidArgument, match="drive must be a GearedDrive"):
        fp.unmodelled_plant(two_link, "small")  # type: ignore[arg-type]


# -- the study -------------------------------------------------------------------------------
def test_default_controllers_follow_the_registry():
    names = default_controllers()
    assert names[:9] == [
        "pd",
        "pd-gravity",
        "ctc",
        "fl-thesis",
        "nctc",
        "nctc-retrained",
        "nctc-online",
        "nfl",
        "nfl-retrained",
    ]
    # the later laws appear exactly when they are registered
    assert names[9:] == [name for name in ("adaptive", "robust", "nn-adaptive") if name in LAWS]


def test_thesis_mass_change_on_both_plants(tmp_path):
    comparison = fp.compare(
        ["mass-change-0", "mass-change-1s"], ["pd", "ctc"], out=tmp_path, progress=False
    )
    for plant in ("pinocchio", "mujoco"):
        # CTC with the nominal model after the change from t = 0: 0.0277 / 0.1048 rad on both
        # engines (design/mujoco-plant.md; thesis Fig. 5.5-5.6 read 0.027 / 0.09).
        row = comparison.row("mass-change-0", plant, "ctc")
        np.testing.assert_allclose(row.max_error, [0.0277, 0.1048], rtol=0.01)
        # the change at 1 s, halfway through the move, leaves the first second ideal
        # (1.1e-4 rad at most) and then hits a decelerating arm: a different, smaller peak
        late = comparison.runs[("mass-change-1s", plant, "ctc")]
        assert late.metrics_between(0.0, 0.999).max_abs_error[1] < 2e-4
        assert 1e-3 < comparison.row("mass-change-1s", plant, "ctc").worst_error < 0.1048
        # PD without a model is far worse than CTC with the wrong one
        assert comparison.row("mass-change-0", plant, "pd").worst_error > 3 * row.worst_error
        assert row.compute_time is not None and row.compute_time > 0.0
        assert row.peak_torque is not None and len(row.peak_torque) == 2
    files = {p.relative_to(tmp_path).as_posix() for p in tmp_path.rglob("*") if p.is_file()}
    assert files == {
        "table.md",
        "table.json",
        "figures/mass-change-0.png",
        "figures/mass-change-1s.png",
    }
    table = json.loads((tmp_path / "table.json").read_text())
    assert len(table["rows"]) == 2 * 2 * 2  # scenarios x plants x controllers
    assert "| mujoco | ctc | 0.105 |" in (tmp_path / "table.md").read_text()


def test_ur5_payload_and_the_drive_scenarios_run_where_they_can(ur5):
    comparison = fp.compare(["payload-ur5", "drive-full"], ["ctc"], progress=False)
    # At the end of the move (q = 1 rad, at rest) CTC with the nominal model balances the
    # payload's gravity torque Δg with its outer loop: M̂ K_p e = Δg, so
    # e = M̂⁻¹ Δg / K_p. The shoulder, elbow and first joint are that close to rest at
    # t = 2 s that their final errors are within 20 % of it (0.0076, -0.022, 0.063 rad).
    q = np.ones(6)
    loaded = ur5.with_payload(1.0, "tool0")
    steady = np.linalg.solve(ur5.mass_matrix(q), loaded.gravity_torque(q) - ur5.gravity_torque(q))
    steady /= 100.0
    for plant in ("pinocchio", "mujoco"):
        final = comparison.runs[("payload-ur5", plant, "ctc")].error[-1]
        np.testing.assert_allclose(final[:3], steady[:3], rtol=0.2)
    full = comparison.row("drive-full", "mujoco", "ctc")
    assert 5e-3 < full.worst_error < 5e-2  # the drives' friction and rotor inertia dominate
    # The table reports the *true* error; through the encoder it differs from the measured
    # one by at most half a count.
    run = comparison.runs[("drive-full", "mujoco", "ctc")]
    assert run.info["plant"] == "mujoco+encoder+delay"
    with pytest.raises(fp.InvalidArgument, match="'mujoco' only"):
        fp.compare(["drive-full"], ["ctc"], plants=["pinocchio"], progress=False)


def test_bad_study_input():
    with pytest.raises(fp.InvalidArgument, match="scenarios: unknown"):
        fp.compare(["moon-landing"], ["ctc"], progress=False)
    with pytest.raises(fp.InvalidArgument, match="controllers: unknown"):
        fp.compare(["mass-change-0"], ["ctc", "lqr"], progress=False)
    with pytest.raises(fp.InvalidArgument, match="controllers: unknown"):
        fp.compare(["mass-change-0"], ["pd-retrained"], progress=False)
    with pytest.raises(fp.InvalidArgument, match="controllers: unknown"):
        fp.compare(["mass-change-0"], ["fl-task"], progress=False)  # a frame, not the joints
    with pytest.raises(fp.InvalidArgument, match="plants: unknown"):
        fp.compare(["mass-change-0"], ["ctc"], plants=["gazebo"], progress=False)
    with pytest.raises(fp.InvalidArgument, match="iterations"):
        fp.compare(["mass-change-0"], ["ctc"], iterations=0, progress=False)
    with pytest.raises(fp.InvalidArgument, match="seed"):
        fp.compare(["mass-change-0"], ["ctc"], seed=1.5, progress=False)  # type: ignore[arg-type]
    assert set(SCENARIOS) >= {"mass-change-0", "payload-ur5", "back-and-forth", "drive-friction"}


def test_trained_networks_are_cached_by_what_made_them(tmp_path, monkeypatch):
    # a private cache; tiny trainings: this checks the keys and the round trip, not the fit
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path))
    entries = ["nctc", "nctc-retrained"]

    def run(**settings):
        return fp.compare(
            ["drive-friction"], entries, plants=["mujoco"], progress=False, **settings
        )

    first = run(samples=500, iterations=3)
    second = run(samples=500, iterations=3)
    # nominal Pinocchio plant and MuJoCo with drives: two networks, two files
    assert len(list((tmp_path / "fbl_pin" / "networks").glob("*.npz"))) == 2
    assert [v["cached"] for v in first.settings["networks"].values()] == [False, False]
    assert [v["cached"] for v in second.settings["networks"].values()] == [True, True]
    # the network read back is the one trained, inputs included (the drive plant's NCTC
    # sees q̇_2 on joint 2): the same runs to the last bit
    for entry in entries:
        np.testing.assert_array_equal(
            first.runs[("drive-friction", "mujoco", entry)].tau,
            second.runs[("drive-friction", "mujoco", entry)].tau,
        )
    # another training size is another network; cache=False trains and writes nothing
    run(samples=600, iterations=3)
    assert len(list((tmp_path / "fbl_pin" / "networks").glob("*.npz"))) == 4
    fresh = run(samples=700, iterations=3, cache=False)
    assert not any(v["cached"] for v in fresh.settings["networks"].values())
    assert len(list((tmp_path / "fbl_pin" / "networks").glob("*.npz"))) == 4


def test_cli_writes_the_table_and_figures(tmp_path, capsys):
    out = tmp_path / "cmp"
    code = main(
        [
            "compare",
            "--scenarios",
            "mass-change-0",
            "--controllers",
            "ctc,pd-gravity",
            "--plants",
            "pinocchio",
            "--out",
            str(out),
            "--no-cache",
        ]
    )
    assert code == 0
    printed = capsys.readouterr()
    assert "| pinocchio | ctc | 0.105 |" in printed.out
    assert "compare" in printed.err  # the progress bar over the runs
    assert (out / "figures" / "mass-change-0.png").stat().st_size > 10_000
    (tmp_path / "file").write_text("")
    assert main(["compare", "--out", str(tmp_path / "file")]) == 2
    assert "is an existing file" in capsys.readouterr().err
    (tmp_path / "taken").mkdir()
    (tmp_path / "taken" / "figures").write_text("mine")
    assert main(["compare", "--out", str(tmp_path / "taken")]) == 2
    assert "is an existing file" in capsys.readouterr().err
    assert main(["compare", "--controllers", "nope", "--out", str(out)]) == 2
    assert "unknown ['nope']" in capsys.readouterr().err


# -- what it must show -------------------------------------------------------------------------
def test_the_later_laws_meet_their_targets_inside_the_comparison():
    """Issue 13's targets of adaptive and nn-adaptive, as the comparison table reports them.

    Mass change 2/3 -> 2.5/1 kg from t = 0 on the thesis quintic (2 s) and on the 8-s
    back-and-forth move, both plants (the two-link arm's MuJoCo model integrates the same
    dynamics: the rows agree to ~1e-15 rad).
    """
    laws = ["ctc", "adaptive", "robust", "nn-adaptive"]
    comparison = fp.compare(["mass-change-0", "back-and-forth"], laws, progress=False)
    for plant in ("pinocchio", "mujoco"):
        final = {name: comparison.row("mass-change-0", plant, name).final_error for name in laws}
        # adaptive over the last 0.5 s: the literature's 2.28e-4 rad (thesis ch. 2, Spong's
        # robust Slotine-Li design); measured 3.4e-6 / 3.8e-6 rad
        assert np.all(np.array(final["adaptive"]) <= 2.3e-4), final["adaptive"]
        # nn-adaptive, no offline training: >= 10x below nominal CTC on each joint over the
        # last 0.5 s (measured 2.1e-4 / 4.3e-4 against 2.8e-2 / 6.7e-2 rad: 130x)
        assert np.all(10 * np.array(final["nn-adaptive"]) <= np.array(final["ctc"]))
        # The ranking the study's notes state, over the last 0.5 s (worst joint): the
        # parameter-adaptive law, then the neural one, then the robust law's boundary-layer
        # error (1.1e-2 rad, within its stated bound), then the nominal model (6.7e-2 rad).
        worst = {name: max(final[name]) for name in laws}
        assert worst["adaptive"] < worst["nn-adaptive"] < worst["robust"] < worst["ctc"]
        # the repeated move: the last 4-s cycle (there and back) within 1e-5 rad
        # (measured 3.4e-6 / 4.7e-6 rad); the table's last 0.5 s lies inside it
        run = comparison.runs[("back-and-forth", plant, "adaptive")]
        last_cycle = run.metrics_between(4.0).max_abs_error
        assert np.all(np.array(last_cycle) <= 1e-5), last_cycle
        row = comparison.row("back-and-forth", plant, "adaptive")
        assert row.worst_final_error <= max(last_cycle)


@pytest.mark.slow
def test_measured_data_controllers_beat_the_nominal_model_on_unmodelled_drives():
    """Friction and rotor inertia on MuJoCo: networks trained on that plant win by >= 5x.

    The plant is MuJoCo with the geared drives of :data:`fbl_pin.sim.SMALL_ARM_DRIVE`
    (1 N m s/rad viscous and 0.5 N m Coulomb friction, 1 kg m² of rotor inertia per
    joint). CTC and FL use the nominal URDF model; NCTC and NFL are trained on data
    measured on that very plant, at the settings of ``fbl-pin compare`` (10,000 samples,
    the recipes' 500 / 300 LM iterations), trained now (no cache).

    NCTC's networks see every input on a plant with friction: the thesis's selection hides
    q̇_2 from joint 2's network, right for rigid-body dynamics but not for b q̇_2 +
    τ_c sign(q̇_2); with it, joint 2's torque fit stalls at 0.81 N m RMS (training and
    validation alike: no overfitting) and NCTC gains only 1.9x (module notes).
    """
    comparison = fp.compare(
        ["drive-friction"],
        ["ctc", "fl", "fl-thesis", "nctc-retrained", "nfl-ff-retrained", "nfl-retrained"],
        plants=["mujoco"],
        cache=False,
        progress=False,
    )

    def worst(name: str) -> float:
        return comparison.row("drive-friction", "mujoco", name).worst_error

    # the nominal URDF model misses ~1 N m of friction and M + 1 kg m² of inertia:
    # CTC and (joint-space, feed-forward) FL are the same law, ~1.7e-2 rad
    assert worst("ctc") == pytest.approx(worst("fl"), rel=1e-9)
    assert worst("ctc") > 1e-2
    # measured-data controllers, same outer loop (with feed-forward): >= 5x better
    # (measured 32x for NCTC, 9.7x for NFL with feed-forward; over training seeds 0-9
    # 14-32x and 7.7-29x, and each bound below held on every seed: benchmarks/README.md)
    assert worst("ctc") >= 5 * worst("nctc-retrained")
    assert worst("fl") >= 5 * worst("nfl-ff-retrained")
    # why NCTC fits: joint 2's network sees q̇_2, and its torque error is then below the
    # 0.5 N m Coulomb step (measured 0.27 / 0.17 N m RMS; with the thesis's inputs joint 2
    # stalls at 0.81 N m); validation RMS within 10 % of training RMS: no overfitting
    (described,) = (v for k, v in comparison.settings["networks"].items() if k.startswith("nctc"))
    assert described["inputs"] == "all"
    assert max(described["train_rms"]) < 0.5
    np.testing.assert_allclose(described["validation_rms"], described["train_rms"], rtol=0.1)
    # Who falls short, and why: the thesis's NFL law (outer loop K_D ė + K_p e, no
    # feed-forward, eq. 4.42) lags the reference by itself: with the exact model on the
    # ideal plant, fl-thesis has 1.34e-2 rad. Trained on the drives' data, NFL removes the
    # model error and is left near that floor (within 25 %; over training seeds 0-9
    # 1.03-1.12 times it, seed 0 1.11: benchmarks/README.md), while fl-thesis with the URDF
    # model has 3.0e-2 rad, 2.24 times the floor (no network: the same on every seed).
    # Their ratio, 2.00-2.17 over those seeds, is not asserted: it sits on the 2x that
    # "halves" would say. (NCTC trained on the *nominal* plant, not run here to keep the
    # test short, carries CTC's model error: `fbl-pin compare --scenarios drive-friction`
    # gives 1.8e-2 rad.)
    ideal = fp.simulate(
        fp.load_robot("two_link"),
        fp.make_controller("fl-thesis", fp.load_robot("two_link")),
        quintic(),
    )
    floor = max(ideal.metrics.max_abs_error)
    assert worst("nfl-retrained") == pytest.approx(floor, rel=0.25)
    assert worst("fl-thesis") >= 2 * floor


@pytest.mark.slow
def test_measured_data_controllers_learn_through_an_encoder_and_a_delay():
    """drive-full: the drives of drive-friction read through encoders, one sample late.

    The encoder's 1.53e-5 rad per count makes second differences of the recorded counts
    noisy by ~r / dt² (15 rad/s²), more than the excitation's accelerations; unsmoothed,
    NCTC trained on those data leaves the arm 12 rad off (measured; training RMS 29 / 14
    N m). The study smooths the counts first (Savitzky-Golay, 201 samples:
    :data:`fbl_pin.learning.smoothing.ENCODER_SMOOTHING_WINDOW`) and pairs each motion
    with the command of the sample before (the drive's delay). The networks then win by
    the 5x of drive-friction (measured 16x for NCTC, 17x for NFL with feed-forward, at
    the settings of ``fbl-pin compare``, trained now).
    """
    comparison = fp.compare(
        ["drive-full"],
        ["ctc", "fl", "nctc-retrained", "nfl-ff-retrained"],
        plants=["mujoco"],
        cache=False,
        progress=False,
    )

    def worst(name: str) -> float:
        return comparison.row("drive-full", "mujoco", name).worst_error

    assert worst("ctc") > 1e-2  # the URDF model misses the drives (1.7e-2 rad)
    assert worst("ctc") >= 5 * worst("nctc-retrained")
    assert worst("fl") >= 5 * worst("nfl-ff-retrained")
    networks = comparison.settings["networks"].values()
    assert {described["smoothing_window"] for described in networks} == {201}
    # the quantisation is averaged out of the fit: training RMS measured NCTC 0.86 / 0.57
    # and NFL 0.87 / 0.59 N m, against 29 / 14 unsmoothed. What remains over
    # drive-friction's 0.27 / 0.17 is the label error the smoothed counts still carry:
    # quantising an ideal run's positions afterwards and smoothing them at 201 leaves
    # 0.70 / 0.40 N m RMS (the quantisation left over and the filter's bias). Over
    # training seeds 0-9 (benchmarks/README.md) NCTC's worse joint fits to 0.82-0.89 N m,
    # NFL's (α̂ + β̂ v, a harder fit of the same labels) to 0.87-1.57: bounds 1.2 and 2 N m,
    # at least 7 times below the unsmoothed fits' 14 / 29 N m (seed 0's NFL was within
    # the former single bound of 1.2; 5 of the 10 seeds are not).
    bounds = {"nctc": 1.2, "nfl": 2.0}
    for key, described in comparison.settings["networks"].items():
        assert max(described["train_rms"]) < bounds[key.split()[0]], key
