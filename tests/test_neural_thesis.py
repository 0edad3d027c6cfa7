"""The thesis recipe: pattern back-propagation (eq. 3.8-3.12), causal differences, its bound."""

from __future__ import annotations

import numpy as np
import pytest

import fbl_pin as fp
from fbl_pin.controllers import NeuralComputedTorque
from fbl_pin.exceptions import InvalidArgument, TrainingDiverged
from fbl_pin.learning import collect_plant_data, default_excitation_gains, nctc_data
from fbl_pin.learning.experiment import backward_differences
from fbl_pin.learning.network_cache import cached_network
from fbl_pin.learning.recipes import (
    THESIS_RECIPE,
    THESIS_RECIPE_WITH_BIASES,
    thesis_model,
    thesis_nfl_features,
    thesis_nfl_model,
    train_nctc,
    train_thesis_nctc,
    train_thesis_nfl,
)
from fbl_pin.neural import NeuralModel
from fbl_pin.neural.pattern_training import train_pattern_backprop
from fbl_pin.trajectory import Quintic


def _one_hidden_layer_model(seed: int = 3) -> NeuralModel:
    return NeuralModel(2, [(0, 1)], hidden=(3,), output_activation="bipolar", seed=seed)


def test_one_pattern_is_the_thesis_increment():
    """One epoch over two patterns applies eq. 3.9-3.12 twice, written out here by hand."""
    model = _one_hidden_layer_model()
    net = model.subnetworks[0]
    theta = net.parameters
    theta[6:9] = 0.0  # hidden biases (eq. 3.6 has none)
    theta[12:] = 0.0  # output bias
    net.set_parameters(theta)
    features = np.array([[0.3, -0.7], [1.0, 1.0], [-1.0, -1.0]])
    targets = np.array([[0.2], [5.0], [-5.0]])
    model.fit_scalers(features, targets)
    v, w = np.array(net.weights(0)), np.array(net.weights(1))
    eta = 0.3
    for n in range(2):  # the first two patterns, in order
        x = model.input_scaler.transform(features[n : n + 1])[0]
        d = model.output_scaler.transform(targets[n : n + 1])[0]
        y = np.tanh(0.5 * v @ x)  # eq. 3.6, Γ(s) = 2 / (1 + e^-s) − 1
        z = np.tanh(0.5 * w @ y)  # eq. 3.7
        delta_z = 0.5 * (d - z) * (1.0 - z**2)  # eq. 3.9
        delta_y = (1.0 - y**2) * (w.T @ delta_z)  # eq. 3.10
        w = w + eta * np.outer(delta_z, y)  # eq. 3.11
        v = v + eta * np.outer(delta_y, x)  # eq. 3.12
    train_pattern_backprop(
        model,
        features[:2],
        targets[:2],
        learning_rate=eta,
        max_epochs=1,
        error_goal=0.0,
        shuffle=False,
        progress=False,
    )
    # Same arithmetic in another order: equal to rounding.
    np.testing.assert_allclose(net.weights(0), v, rtol=0, atol=1e-15)
    np.testing.assert_allclose(net.weights(1), w, rtol=0, atol=1e-15)
    np.testing.assert_array_equal(net.biases(0), 0.0)  # held at zero without biases=True
    np.testing.assert_array_equal(net.biases(1), 0.0)


def test_error_goal_stops_and_bad_models_are_refused():
    model = _one_hidden_layer_model()
    rng = np.random.default_rng(0)
    features = rng.uniform(-1, 1, (200, 2))
    targets = np.tanh(features[:, :1] - 0.5 * features[:, 1:])
    report = train_pattern_backprop(
        model,
        features,
        targets,
        learning_rate=0.2,
        error_goal=1e-2,
        max_epochs=500,
        progress=False,
    )
    # Stopped by the goal, at or below it: the epoch's MSE is what the goal is checked on.
    assert report.stop_reasons == ("goal",)
    assert report.train_history[0][-1] <= 1e-2
    assert report.iterations < 500
    linear = NeuralModel(2, [(0, 1)], hidden=(3,), seed=0)
    with pytest.raises(InvalidArgument, match="bipolar output"):
        train_pattern_backprop(linear, features, targets, progress=False)


def test_backward_differences_are_exact_on_a_parabola_and_causal():
    """q = a t² + b t: ∇q/dt = a (2t − dt) + b, ∇²q/dt² = 2a exactly (to rounding)."""
    dt, a, b = 1e-3, 0.7, -0.2
    t = np.arange(50) * dt
    q = np.stack([a * t**2 + b * t, -a * t**2], axis=1)
    q_k, dq, ddq = backward_differences(q, dt)
    np.testing.assert_allclose(q_k, q[2:])
    np.testing.assert_allclose(dq[:, 0], a * (2 * t[2:] - dt) + b, atol=1e-10)
    np.testing.assert_allclose(ddq[:, 0], 2 * a, atol=1e-7)  # 1e-16 / dt² of rounding
    np.testing.assert_allclose(ddq[:, 1], -2 * a, atol=1e-7)
    # Causal: a change of q at sample 30 leaves every estimate before it unchanged.
    changed = q.copy()
    changed[30:] += 1e-3
    _, dq2, ddq2 = backward_differences(changed, dt)
    np.testing.assert_array_equal(dq2[:28], dq[:28])  # row i is instant i + 2
    np.testing.assert_array_equal(ddq2[:28], ddq[:28])


def test_thesis_recipe_uses_causal_differences_paired_at_the_sampling_instant():
    plant = fp.load_robot("two_link")
    reference = Quintic([0.0, 0.0], [1.0, 1.0], 0.2)
    data = collect_plant_data(plant, reference, 100, differences="backward")
    pd = fp.controllers.PD(plant, default_excitation_gains(plant))
    run = fp.simulate(plant, pd, reference, 102 * 1e-3)
    # τ_k at t_k with ∇q_k / dt, ∇²q_k / dt² (thesis §3.5), k = 2 .. 101.
    np.testing.assert_allclose(data.time, run.time[2:102], atol=1e-12)
    np.testing.assert_array_equal(data.tau, run.tau[2:102])
    np.testing.assert_allclose(data.ddq, np.diff(run.q, 2, axis=0)[:100] / 1e-6, rtol=1e-9)
    assert data.info["differences"] == "backward"
    assert THESIS_RECIPE.differences == "backward"
    with pytest.raises(InvalidArgument, match="differences"):
        collect_plant_data(plant, reference, 100, differences="forward")  # type: ignore[arg-type]


def test_thesis_model_is_the_thesis_network():
    model = thesis_model(2, seed=0)
    assert model.output_activation == "bipolar"  # Γ in every layer, eq. 3.7
    assert model.output_limit == 0.9  # torques scaled inside Γ's open range (−1, 1)
    for net in model.subnetworks:
        assert net.layer_sizes[1:] == (10, 5, 1)  # §3.3.1
        for layer in range(net.n_layers):
            np.testing.assert_array_equal(net.biases(layer), 0.0)


@pytest.mark.slow
def test_thesis_recipe_bound():
    """NCTC nominal max error with the thesis recipe and with biases added.

    The thesis reports 4.5e-3 rad on both links. Bias-free (its eq. 3.6-3.7) every layer is
    odd, z(−x) = −z(x): the fit stalls at 13.5 / 8.8 N m RMS and the error is an order of
    magnitude above the bound (recorded 0.028 / 0.040 rad after 30 epochs, 0.029 / 0.12
    after 100). With biases and 300 epochs (THESIS_RECIPE_WITH_BIASES) link 1 is within
    the bound and link 2 is not (recorded 3.7e-3 / 7.3e-3 rad, seed 0; over seeds 0-7
    median 6.8e-3 / 1.1e-2, 0 of 8 within, studies.thesis.thesis_recipe_seeds): the
    thesis's figure is not reached by its own recipe
    (test_smallest_change_that_reaches_the_thesis_bound names the change that reaches
    it). Bounds: 4.5e-3 on link 1 (83 % of it
    recorded) and, on link 2, between the bound and 2x it (recorded 1.6x). The network is
    cached in the user cache by recipe, seed and data (the entry `fbl-pin reproduce`
    writes), so a second run does not retrain.
    """
    plant = fp.load_robot("two_link")
    quintic = Quintic([0.0, 0.0], [1.0, 1.0], 2.0)
    model = _reproduction_network(plant, THESIS_RECIPE_WITH_BIASES, 300)
    link1, link2 = fp.simulate(plant, NeuralComputedTorque(model), quintic).metrics.max_abs_error
    assert link1 <= 4.5e-3
    assert 4.5e-3 < link2 < 2 * 4.5e-3
    # Bias-free, 30 epochs (the quick reproduction's entry): an order of magnitude off.
    bias_free = _reproduction_network(plant, THESIS_RECIPE, 30)
    errors = fp.simulate(plant, NeuralComputedTorque(bias_free), quintic).metrics.max_abs_error
    assert min(errors) > 3 * 4.5e-3  # recorded 0.028 / 0.040 rad


def _reproduction_network(plant, recipe, epochs):
    """The thesis-recipe network `fbl-pin reproduce` caches for seed 0 (trained if absent)."""

    def train() -> NeuralModel:
        data = nctc_data(plant, seed=0, samples=recipe.samples, differences=recipe.differences)
        model = thesis_model(2, 0, recipe)
        train_thesis_nctc(model, data, seed=0, recipe=recipe, max_epochs=epochs)
        return model

    description = {
        "role": "nctc",
        "recipe": "thesis",
        "seed": 0,
        "data": "nctc-backward",
        "robot": plant.name,
        "masses": plant.masses.tolist(),
        "samples": recipe.samples,
        "epochs": epochs,
        "recipe_settings": recipe.to_dict(),
        "fine_tuned_from": None,
    }
    return cached_network(description, train, robot=plant.name, role="nctc")[0]


@pytest.mark.slow
def test_smallest_change_that_reaches_the_thesis_bound():
    """The thesis's own network, trained by LM on centred differences, is within 4.5e-3 rad.

    Same 10-5-1 sub-networks, bipolar output and biases (THESIS_RECIPE_WITH_BIASES's
    network), same 10,000 samples of the same excitation (seed 0); two named changes: the
    trainer (Levenberg–Marquardt, 500 iterations, instead of pattern back-propagation) and
    the data's differences (interval-centred instead of backward, the library default).
    Recorded, seed 0: 1.35e-3 / 2.49e-3 rad. Either change alone is not enough on seed 0:
    LM on the backward differences gives 3.2e-3 / 5.5e-3 rad (seeds 1, 2: 2.0e-3 / 3.0e-3
    and 2.1e-3 / 3.5e-3, within), pattern back-propagation 3.7e-3 / 7.3e-3 (README, "NCTC,
    thesis recipe"). The thesis's backward differences label τ_k with the mean acceleration
    over [t_(k-2), t_k], produced by τ_(k-2) and τ_(k-1): a label 1.5 samples behind the
    torque (fbl_pin.learning.experiment), which the interval pairing removes. Bound: the
    thesis's 4.5e-3 on both links, 1.8x above the recorded link 2.
    """
    from fbl_pin.studies.thesis import thesis_recipe_seeds

    errors = thesis_recipe_seeds([0], trainer="lm", differences="interval")
    assert errors["seed"] == [0.0]
    assert errors["link1"][0] <= 4.5e-3
    assert errors["link2"][0] <= 4.5e-3


def test_thesis_recipe_refuses_other_settings():
    plant = fp.load_robot("two_link")
    with pytest.raises(InvalidArgument, match="recipe"):
        train_nctc(plant, recipe="matlab")  # type: ignore[arg-type]
    with pytest.raises(InvalidArgument, match="fixes the method"):
        train_nctc(plant, recipe="thesis", method="backprop")


def test_literal_nfl_is_the_pd_loop():
    """The thesis's NFL read literally learns τ = v and so is PD without gravity compensation.

    Every pattern of the §4.5 data has τ = v (the PD output); the network fits the identity
    in v (torque RMS ~1e-3 N m here, 2,000 samples and 50 LM iterations), so in closed
    loop τ = N(q, q̇, K_D ė + K_p e) ≈ K_D ė + K_p e: the run equals plain PD with the same
    gains to 1e-3 rad (the fit's residual over K_p), with PD's gravity sag of 1.47 / 0.75 rad.
    """
    plant = fp.load_robot("two_link")
    data = fp.nfl_data(plant, seed=2, samples=2000)
    np.testing.assert_array_equal(data.pd_output, data.tau)  # "v is taken to be τ"
    model, report = fp.train_literal_nfl(plant, seed=2, data=data, iterations=50)
    assert max(report.train_rms) < 0.05  # N m: the identity is easy to fit
    quintic = Quintic([0.0, 0.0], [1.0, 1.0], 2.0)
    literal = fp.make_controller("nfl-literal", plant, network=model)
    assert isinstance(literal, fp.LiteralNeuroFeedbackLinearization)
    run = fp.simulate(plant, literal, quintic)
    pd = fp.simulate(plant, fp.PD(plant, fp.Gains.from_values(2, [100, 100], [20, 20])), quintic)
    np.testing.assert_allclose(run.error, pd.error, atol=1e-3)
    np.testing.assert_allclose(run.metrics.max_abs_error, [1.467, 0.747], rtol=0.01)
    with pytest.raises(InvalidArgument, match="v1"):  # an NCTC network: [q, q̇, q̈] inputs
        fp.LiteralNeuroFeedbackLinearization(fp.train_nctc(plant, samples=200, iterations=2)[0])


def test_network_cache_hits_misses_and_repairs(tmp_path):
    """A network is trained once per description; a damaged entry is trained again."""
    from fbl_pin.learning.network_cache import _code_only

    plant = fp.load_robot("two_link")
    trained = []

    def train() -> NeuralModel:
        trained.append(1)
        return fp.train_nctc(plant, samples=200, iterations=2)[0]

    description = {"role": "nctc", "seed": 0, "samples": 200}
    first, hit = cached_network(description, train, robot=plant.name, role="nctc", folder=tmp_path)
    assert not hit and len(trained) == 1
    again, hit = cached_network(description, train, robot=plant.name, role="nctc", folder=tmp_path)
    assert hit and len(trained) == 1
    for a, b in zip(first.subnetworks, again.subnetworks, strict=True):
        np.testing.assert_array_equal(a.parameters, b.parameters)  # bit-identical file
    _, hit = cached_network(
        {**description, "seed": 1}, train, robot=plant.name, role="nctc", folder=tmp_path
    )
    assert not hit and len(trained) == 2
    for entry in tmp_path.glob("*.npz"):
        entry.write_bytes(b"not a network")
    _, hit = cached_network(description, train, robot=plant.name, role="nctc", folder=tmp_path)
    assert not hit and len(trained) == 3
    # The key follows the code, not its prose.
    code = b'def f():\n    """one"""\n    return 1\n'
    assert _code_only(code) == _code_only(code.replace(b"one", b"two"))
    assert _code_only(code) != _code_only(code.replace(b"return 1", b"return 2"))


def test_network_key_follows_the_engines_versions(monkeypatch: pytest.MonkeyPatch) -> None:
    """Another MuJoCo (or Pinocchio, CasADi, numpy) release: another key, trained again."""
    from fbl_pin.learning import network_cache

    description = {"role": "nctc", "seed": 0}
    key = network_cache.network_key(description)
    installed = network_cache._engine_version
    for engine in network_cache._ENGINES:
        network_cache._source_digest.cache_clear()
        monkeypatch.setattr(
            network_cache,
            "_engine_version",
            lambda name, engine=engine: "0.0.0" if name == engine else installed(name),
        )
        assert network_cache.network_key(description) != key, engine
    network_cache._source_digest.cache_clear()
    monkeypatch.setattr(network_cache, "_engine_version", installed)
    assert network_cache.network_key(description) == key


def test_cli_train_recipe_thesis(tmp_path, capsys):
    from fbl_pin.cli import main
    from fbl_pin.neural import load_model

    out = tmp_path / "thesis.npz"
    args = ["train", "--recipe", "thesis", "--iterations", "1", "--samples", "200"]
    assert main([*args, "--out", str(out), "--no-progress"]) == 0
    assert "thesis recipe, pattern-backprop" in capsys.readouterr().out
    model = load_model(out, expected_role="nctc")
    assert model.output_activation == "bipolar"
    assert model.training_info["recipe"]["name"] == "thesis"
    assert all(not net.biases(layer).any() for net in model.subnetworks for layer in range(3))
    # Both NFL roles: the thesis's black box (q, q̇, v) -> τ, a file of the literal law.
    for role, reading in (("nfl", "v = realised acceleration"), ("nfl-literal", "literal")):
        out = tmp_path / f"{role}.npz"
        assert main([*args, "--role", role, "--out", str(out), "--no-progress"]) == 0
        printed = capsys.readouterr().out
        assert "thesis recipe, pattern-backprop" in printed
        assert ("--controller nfl-literal" in printed) == (role == "nfl")
        network = load_model(out, expected_role="nfl-literal")
        assert network.feature_names == ("q1", "q2", "dq1", "dq2", "v1", "v2")
        assert network.training_info["reading"].startswith(reading)
        assert network.training_info["data"]["differences"] == "backward"
        assert all(not net.biases(layer).any() for net in network.subnetworks for layer in range(3))


def test_nfl_thesis_recipe_is_the_thesis_network_on_causal_differences():
    """Both NFL readings, thesis recipe: §4.5's black box on backward differences (§3.5).

    The network: two 10-5-1 sub-networks (§3.3.1), each of all six inputs q, q̇, v (§4.5
    selects none), bipolar in every layer, biases zero (eq. 3.6-3.7). The data: the noisy
    sine through the PD loop with ``differences="backward"``; with stride 1 the rows are
    consecutive instants, so the estimates must be the backward differences of the
    recorded positions *at* each instant, q̇_k = ∇q_k / dt and q̈_k = ∇²q_k / dt² (an
    interval-centred or central estimate would use q_(k+1) and fail this identity). The
    trained networks' input scalers span exactly the backward-difference features: the
    recipe trained on those data.
    """
    plant = fp.load_robot("two_link")
    data = fp.nfl_data(plant, seed=0, samples=300, stride=1, discard=0, differences="backward")
    dt = data.dt
    np.testing.assert_allclose(data.dq[1:], np.diff(data.q, axis=0) / dt, rtol=1e-9, atol=1e-9)
    np.testing.assert_allclose(data.ddq[2:], np.diff(data.q, 2, axis=0) / dt**2, atol=1e-6)
    np.testing.assert_array_equal(data.pd_output, data.tau)
    for train, reading, v in (
        (fp.train_nfl, "acceleration", data.ddq),
        (fp.train_literal_nfl, "pd-output", data.pd_output),
    ):
        model, report = train(plant, seed=0, data=data, iterations=2, recipe="thesis")
        assert isinstance(model, NeuralModel) and report.method == "pattern-backprop"
        assert model.output_activation == "bipolar"
        assert model.input_indices == ((0, 1, 2, 3, 4, 5),) * 2
        for net in model.subnetworks:
            assert net.layer_sizes == (6, 10, 5, 1)
            assert all(not net.biases(layer).any() for layer in range(3))
        low, high = model.training_envelope
        features = thesis_nfl_features(data, reading)  # type: ignore[arg-type]
        np.testing.assert_allclose(features[:, 4:], v)
        np.testing.assert_allclose(low, features.min(axis=0))
        np.testing.assert_allclose(high, features.max(axis=0))
    # Measured by the recipe itself: the backward differences.
    model, _ = fp.train_nfl(plant, seed=0, samples=200, iterations=1, recipe="thesis")
    assert model.training_info["data"]["differences"] == "backward"
    assert model.training_info["recipe"]["name"] == "thesis"
    with pytest.raises(InvalidArgument, match="fixes the network"):
        fp.train_nfl(plant, recipe="thesis", hidden=(20,))


def _reproduction_nfl(plant, recipe, reading):
    """The NFL thesis-recipe network `fbl-pin reproduce` caches (seed 0: networks seed 2)."""

    def train() -> NeuralModel:
        data = fp.nfl_data(plant, seed=2, samples=recipe.samples, differences="backward")
        model = thesis_nfl_model(2, 2, recipe)
        train_thesis_nfl(model, data, reading, seed=2, recipe=recipe)
        return model

    description = {
        "role": "nfl-literal",
        "recipe": "thesis",
        "seed": 0,
        "data": "nfl-backward",
        "robot": plant.name,
        "masses": plant.masses.tolist(),
        "samples": recipe.samples,
        "epochs": recipe.max_epochs,
        "reading": reading,
        "recipe_settings": recipe.to_dict(),
        "fine_tuned_from": None,
    }
    return cached_network(description, train, robot=plant.name, role="nfl-literal")[0]


@pytest.mark.slow
def test_nfl_thesis_recipe_bound():
    """NFL with the thesis's network and training, measured against the FL law's floor.

    With the thesis's outer loop v = K_D ė + K_p e (eq. 4.42, no q̈_d) even an exact
    linearisation leaves ë + K_D ė + K_p e = q̈_d: the FL floor, max |e| = 0.0133 / 0.0134
    rad for this quintic with the 1 ms zero-order hold (run here with the model-based law;
    q̈_d / K_p peaks at 0.0144). The thesis reports 0.008 / 0.027 rad. Recorded (seed 0 of
    the reproduction, 10,000 samples):

    - the recipe as stated (no biases, 100 epochs), v the realised acceleration:
      0.039 / 0.075 rad, 3.0x / 5.6x the floor. Every layer is odd, so the fit stalls at
      18 / 10 N m RMS (torques span ±350 / ±200 N m on the noisy sine). Bound: 2x to 8x
      the floor on both links, a regime of "several times the floor", with at least 30 %
      margin on each recorded value. It is seed 0's regime, not every seed's: over seeds
      0-7 of the full reproduction (README, "Over training seeds") 4 of 8 fall in the
      band; seeds 6 and 7 reach 1.9x and 1.7x on one link, seeds 4 and 5 11x and more;
    - with biases and 300 epochs: 0.016 / 0.029 rad, 1.20x / 2.15x the floor (fit
      2.4 / 1.4 N m RMS): link 1 near the floor, link 2 on the thesis's 0.027. Bounds:
      link 1 below 1.5x the floor, link 2 between 1.5x and 3x (recorded 2.15x), both with
      25 % margin, and better than bias-free on both links. Over seeds 0-7 (README) 7 of
      8 fall in these bounds (link 1 1.06-1.26x, link 2 1.58-2.97x); seed 2 has them the
      other way round (1.69x / 1.05x);
    - the literal reading (v the PD output, no biases, 100 epochs): the identity τ = v,
      so the PD loop without gravity compensation: plain PD's 1.467 / 0.747 rad to 5 %
      (recorded 1.461 / 0.757 rad, 0.4 % / 1.3 %: the bias-free fit's residual of a few
      N m over K_p = 100 N m/rad).

    The networks are the entries `fbl-pin reproduce` caches (user cache).
    """
    plant = fp.load_robot("two_link")
    quintic = Quintic([0.0, 0.0], [1.0, 1.0], 2.0)
    gains = fp.Gains.from_values(2, [100, 100], [20, 20])
    floor = fp.simulate(plant, fp.FeedbackLinearization(plant, gains, feedforward=False), quintic)
    floor_error = np.asarray(floor.metrics.max_abs_error)
    np.testing.assert_allclose(floor_error, [0.0133, 0.0134], rtol=0.02)

    def errors(model):
        law = fp.LiteralNeuroFeedbackLinearization(model, gains)
        return np.asarray(fp.simulate(plant, law, quintic).metrics.max_abs_error)

    stated = errors(_reproduction_nfl(plant, THESIS_RECIPE, "acceleration"))
    assert np.all(stated > 2 * floor_error) and np.all(stated < 8 * floor_error), stated
    biased = errors(_reproduction_nfl(plant, THESIS_RECIPE_WITH_BIASES, "acceleration"))
    assert biased[0] < 1.5 * floor_error[0], biased
    assert 1.5 * floor_error[1] < biased[1] < 3 * floor_error[1], biased
    assert np.all(biased < stated)
    literal = errors(_reproduction_nfl(plant, THESIS_RECIPE, "pd-output"))
    pd = fp.simulate(plant, fp.PD(plant, gains), quintic).metrics.max_abs_error
    np.testing.assert_allclose(literal, pd, rtol=0.05)


def test_compiled_pattern_update_is_the_casadi_update_bit_for_bit():
    """The epoch's C (real compiler) computes what CasADi's virtual machine computes.

    Both evaluate the same instruction list of eq. 3.6-3.12 in the same order; the C is
    built at -std=c99 (no fused multiply-add contraction) and calls the same libm tanh, so
    the results are bit-identical, which is what lets a machine without a compiler fall
    back to the virtual machine with the same numbers. One chunk of patterns through two
    sub-networks of different inputs, with biases.
    """
    from fbl_pin.neural.pattern_training import CHUNK, _compiled, _one_pattern

    sizes = ((5, 10, 5, 1), (4, 10, 5, 1))
    indices = ((0, 1, 2, 3, 4), (0, 1, 3, 5))
    one_c, chunk_c = _compiled(sizes, indices, 6, True)
    assert one_c.class_name() != "SXFunction" and chunk_c.class_name() != "SXFunction"
    one_vm = _one_pattern(sizes, indices, 6, True)
    chunk_vm = one_vm.mapaccum("pattern_chunk", CHUNK)
    rng = np.random.default_rng(0)
    theta = rng.normal(0.0, 0.5, one_vm.size1_in(0))
    xs = rng.uniform(-1, 1, (6, CHUNK))
    ds = rng.uniform(-0.9, 0.9, (2, CHUNK))
    rates = np.full((2, CHUNK), 0.05)
    compiled = np.asarray(chunk_c(theta, xs, ds, rates))
    virtual = np.asarray(chunk_vm(theta, xs, ds, rates))
    np.testing.assert_array_equal(compiled, virtual)
    assert np.abs(compiled[:, -1] - theta).max() > 1e-3  # the patterns did move the weights


def test_a_diverging_run_raises_training_diverged_and_keeps_the_last_finite_weights():
    """η = 1e300 really overflows: pattern 1 makes the output weights ~1e299; pattern 2 sits
    at the middle of the input box (scaled x = 0, so y = 0 and z = 0 are unsaturated), its
    hidden error signal W₁ᵀ δ_z is ~1e299, η δ overflows to inf and inf · x = inf · 0 is NaN.
    """
    from fbl_pin.neural.pattern_training import _epoch_function

    model = _one_hidden_layer_model()
    features = np.array([[0.3, -0.7], [0.0, 0.0], [1.0, 1.0], [-1.0, -1.0]])
    targets = np.array([[0.2], [0.4], [5.0], [-5.0]])
    model.fit_scalers(features, targets)
    net = model.subnetworks[0]
    start = net.parameters
    start[6:9] = 0.0  # the biases, which biases=False zeroes before the first epoch
    start[12:] = 0.0
    eta = 1e300
    # The epoch itself (not a guard's fiction) leaves non-finite weights.
    epoch = _epoch_function([net.layer_sizes], model.input_indices, 2, False)
    xs = model.input_scaler.transform(features).T
    ds = model.output_scaler.transform(targets).T
    assert not np.isfinite(epoch(start, xs, ds, np.array([eta]))).all()
    with pytest.raises(TrainingDiverged, match=r"epoch 1 .*reduce learning_rate"):
        train_pattern_backprop(
            model,
            features,
            targets,
            learning_rate=eta,
            max_epochs=3,
            error_goal=0.0,
            shuffle=False,
            progress=False,
        )
    # The model holds the last finite weights: those before epoch 1, biases zeroed.
    np.testing.assert_array_equal(net.parameters, start)


def _numpy_epoch(weights: list[np.ndarray], xs: np.ndarray, ds: np.ndarray, eta: float) -> None:
    """Eq. 3.6-3.12 pattern by pattern in numpy, bias-free, updating ``weights`` in place."""
    for x, d in zip(xs, ds, strict=True):
        outputs = [x]
        for w in weights:
            outputs.append(np.tanh(0.5 * w @ outputs[-1]))
        z = outputs[-1]
        delta = 0.5 * (d - z) * (1.0 - z**2)  # eq. 3.9
        increments = []
        for layer in range(len(weights) - 1, -1, -1):
            increments.insert(0, eta * np.outer(delta, outputs[layer]))  # eq. 3.11-3.12
            if layer > 0:  # eq. 3.10, with the weights before this pattern's update
                delta = (1.0 - outputs[layer] ** 2) * (weights[layer].T @ delta)
        for w, increment in zip(weights, increments, strict=True):
            w += increment


def test_sub_networks_that_leave_the_last_features_unused_train_as_numpy_says():
    """4 features, sub-networks on (0, 1) and (1, 2): feature 3 feeds none of them.

    The compiled update takes the whole scaled feature vector (its size is the model's
    n_features, not the largest index used + 1). Two epochs in recorded order equal the
    numpy loop of eq. 3.6-3.12 to 1e-13 (the same arithmetic in another summation order,
    weights and activations of order one over 2 × 40 updates: a few ulp each).
    """
    model = NeuralModel(4, [(0, 1), (1, 2)], hidden=(4, 3), output_activation="bipolar", seed=5)
    rng = np.random.default_rng(1)
    features = rng.uniform(-2.0, 2.0, (40, 4))
    targets = np.stack(
        [np.sin(features[:, 0]) * features[:, 1], features[:, 1] - features[:, 2]], 1
    )
    model.fit_scalers(features, targets)
    xs = model.input_scaler.transform(features)
    ds = model.output_scaler.transform(targets)
    expected = []
    for k, (net, idx) in enumerate(zip(model.subnetworks, model.input_indices, strict=True)):
        weights = [np.array(net.weights(layer)) for layer in range(net.n_layers)]
        for _ in range(2):
            _numpy_epoch(weights, xs[:, list(idx)], ds[:, [k]], 0.1)
        expected.append(weights)
    train_pattern_backprop(
        model,
        features,
        targets,
        learning_rate=0.1,
        max_epochs=2,
        error_goal=0.0,
        shuffle=False,
        progress=False,
    )
    for net, weights in zip(model.subnetworks, expected, strict=True):
        for layer, w in enumerate(weights):
            np.testing.assert_allclose(net.weights(layer), w, rtol=0, atol=1e-13)
            np.testing.assert_array_equal(net.biases(layer), 0.0)
    initial = NeuralModel(4, [(0, 1), (1, 2)], hidden=(4, 3), output_activation="bipolar", seed=5)
    assert np.abs(initial.subnetworks[0].weights(0) - expected[0][0]).max() > 1e-3  # it moved


def test_the_chunked_epoch_is_the_sequential_one_pattern_updates():
    """N = 503 > CHUNK: one mapaccum chunk of 500 and 3 one-pattern calls (compiled C) equal
    503 calls of the one-pattern update in CasADi's virtual machine, to 1e-12 (the same
    instruction list; only the compiler's evaluation of it differs, to rounding)."""
    from fbl_pin.neural.pattern_training import CHUNK, _epoch_function, _one_pattern

    sizes = ((3, 10, 5, 1), (2, 10, 5, 1))
    indices = ((0, 1, 2), (1, 3))
    n = CHUNK + 3
    rng = np.random.default_rng(4)
    one = _one_pattern(sizes, indices, 4, True)
    theta = rng.normal(0.0, 0.5, one.size1_in(0))
    xs = rng.uniform(-1, 1, (4, n))
    ds = rng.uniform(-0.9, 0.9, (2, n))
    rate = np.array([0.05, 0.02])
    sequential = theta
    for column in range(n):
        sequential = np.asarray(one(sequential, xs[:, column], ds[:, column], rate)).ravel()
    chunked = _epoch_function(sizes, indices, 4, True)(theta, xs, ds, rate)
    np.testing.assert_allclose(chunked, sequential, rtol=0, atol=1e-12)
    assert np.abs(sequential - theta).max() > 1e-2  # 503 patterns did move the weights


@pytest.mark.parametrize("iterations", [0, -3])
def test_recipes_refuse_a_non_positive_iteration_budget(two_link, iterations):
    """0 used to mean "the default" silently (``iterations or DEFAULT``); now it is refused,
    before any data are collected."""
    for train in (train_nctc, fp.train_nfl, fp.train_literal_nfl):
        with pytest.raises(InvalidArgument, match="iterations must be an integer >= 1"):
            train(two_link, iterations=iterations)
