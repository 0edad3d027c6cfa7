"""The training protocol every trainer of the neural models follows, and its report.

A model is trained part by part: one sub-network per output of a
:class:`~fbl_pin.neural.NeuralModel`, one (α_i, β_i) pair per joint of an
:class:`~fbl_pin.neural.AffineNeuralModel`; the parts share no weights. Every trainer
holds out a seeded validation split, optionally stops a part when its validation loss has
not improved for ``patience`` iterations and then puts back the weights of the best
validation loss, and runs single-threaded behind one progress bar. The trainers are
deterministic: the same model seed and training seed give bit-identical weights on the
same machine. Losses are mean squared errors in scaled units (outputs scaled to about ±1).

The trainers themselves are in :mod:`fbl_pin.neural.model_training` and
:mod:`fbl_pin.neural.affine_training`; the Levenberg–Marquardt iteration they share is in
:mod:`fbl_pin.neural.levenberg_marquardt`.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any, Protocol

import numpy as np
from numpy.typing import NDArray
from threadpoolctl import threadpool_limits
from tqdm import tqdm

from .._validation import check_positive
from ..exceptions import InvalidArgument


@dataclass(frozen=True)
class TrainingReport:
    """Outcome of one training run.

    Attributes
    ----------
    method : str
        ``"backprop"``, ``"levenberg-marquardt"`` or ``"levenberg-marquardt-affine"``.
    train_loss : float
        Mean squared error on the training split, scaled units, averaged over outputs, at the
        returned weights.
    validation_loss : float or None
        The same on the validation split; None without a validation split.
    train_time : float
        Wall-clock training time [s].
    iterations : int
        Epochs (backprop) or accepted LM iterations, maximum over the sub-networks.
    iterations_per_output : tuple of int
        The same per sub-network.
    train_rms : numpy.ndarray, shape (n_outputs,)
        RMS error on the training split in the outputs' physical units (e.g. [N m]).
    validation_rms : numpy.ndarray or None
        The same on the validation split.
    stop_reasons : tuple of str
        Why each sub-network stopped: "max_iterations", "early_stopping", "gradient",
        "mu_max" or "goal".
    seed : int
        Training seed (validation split, shuffling).
    n_train, n_validation : int
        Number of samples in each split.
    train_history, validation_history : tuple of numpy.ndarray
        Per sub-network, the loss after each epoch/iteration (index 0: before training).
    """

    method: str
    train_loss: float
    validation_loss: float | None
    train_time: float
    iterations: int
    iterations_per_output: tuple[int, ...]
    train_rms: NDArray[np.float64]
    validation_rms: NDArray[np.float64] | None
    stop_reasons: tuple[str, ...]
    seed: int
    n_train: int
    n_validation: int
    train_history: tuple[NDArray[np.float64], ...]
    validation_history: tuple[NDArray[np.float64], ...]


@dataclass(frozen=True)
class PartResult:
    """How the training of one part (sub-network or joint) ended.

    Attributes
    ----------
    iterations : int
        Epochs or accepted iterations run.
    reason : str
        Why it stopped (see :attr:`TrainingReport.stop_reasons`).
    train_history, validation_history : list of float
        Loss (scaled units) before training and after each epoch/iteration; NaN without a
        validation split.
    """

    iterations: int
    reason: str
    train_history: list[float]
    validation_history: list[float]


class Parameterised(Protocol):
    """A part under training: its flat parameter vector can be read and overwritten."""

    def parameters(self) -> NDArray[np.float64]:
        """Copy of the part's flat parameters."""
        ...

    def assign(self, theta: NDArray[np.float64]) -> None:
        """Overwrite the part's flat parameters (unvalidated)."""
        ...


def validation_split(
    n_samples: int, fraction: Any, rng: np.random.Generator
) -> tuple[NDArray[np.intp], NDArray[np.intp]]:
    """Seeded split of ``n_samples`` samples into sorted training and validation rows.

    Parameters
    ----------
    n_samples : int
        Number of samples, at least 2.
    fraction : float
        Fraction held out for validation, in [0, 1); when positive, at least one sample and
        at most ``n_samples - 1``.
    rng : numpy.random.Generator
        Draws one permutation of the samples.

    Returns
    -------
    train, validation : numpy.ndarray of int
        Row indices, each sorted.

    Raises
    ------
    InvalidArgument
        If ``fraction`` is not in [0, 1).
    """
    share = check_positive("validation_fraction", fraction, allow_zero=True)
    if share >= 1.0:
        raise InvalidArgument(f"validation_fraction must be in [0, 1); got {share}")
    n_val = min(n_samples - 1, max(1, round(share * n_samples))) if share > 0.0 else 0
    order = rng.permutation(n_samples)
    return np.sort(order[n_val:]), np.sort(order[:n_val])


class EarlyStopping:
    """Track a part's best validation loss; report when it has not improved for ``patience``.

    Parameters
    ----------
    part : Parameterised
        The part whose weights are kept at the best validation loss.
    enabled : bool
        Whether to stop early; ignored (off) when ``initial`` is NaN (no validation split).
    patience : int
        Updates without improvement before stopping.
    initial : float
        Validation loss before training.
    """

    def __init__(self, part: Parameterised, enabled: bool, patience: int, initial: float) -> None:
        self.part = part
        self.enabled = enabled and not math.isnan(initial)
        self.patience = patience
        self.best = initial
        self.best_theta = part.parameters()
        self.fails = 0

    def update(self, validation_loss: float) -> bool:
        """Record a loss; return True when training should stop."""
        if not self.enabled:
            return False
        if validation_loss < self.best:
            self.best, self.best_theta, self.fails = validation_loss, self.part.parameters(), 0
            return False
        self.fails += 1
        return self.fails >= self.patience

    def restore(self) -> None:
        """Put back the weights of the best validation loss."""
        if self.enabled:
            self.part.assign(self.best_theta)


def train_parts(
    method: str,
    labels: Sequence[str],
    steps_per_part: int,
    progress: bool,
    train_part: Callable[[int, tqdm], PartResult],
) -> tuple[list[PartResult], float]:
    """Run ``train_part(k, bar)`` for every part, single-threaded, behind one progress bar.

    Parameters
    ----------
    method : str
        Name shown on the bar.
    labels : sequence of str
        One name per part, shown on the bar while it trains.
    steps_per_part : int
        Maximum epochs/iterations of a part (the bar's share of it).
    progress : bool
        Show the tqdm bar.
    train_part : callable
        Trains part ``k``, advancing the bar by one per epoch/iteration.

    Returns
    -------
    results : list of PartResult
    elapsed : float
        Wall-clock time [s].
    """
    start = time.perf_counter()
    results = []
    with (
        threadpool_limits(1),  # multi-threaded BLAS is ~10-40x slower on these small products
        tqdm(
            total=steps_per_part * len(labels), desc=method, disable=not progress, leave=False
        ) as bar,
    ):
        for k, label in enumerate(labels):
            bar.set_description(f"{method} {label}")
            result = train_part(k, bar)
            bar.update(steps_per_part - result.iterations)
            results.append(result)
    return results, time.perf_counter() - start


def make_report(
    method: str,
    seed: int,
    results: Sequence[PartResult],
    elapsed: float,
    losses: tuple[Sequence[float], Sequence[float] | None],
    rms: tuple[NDArray[np.float64], NDArray[np.float64] | None],
    sizes: tuple[int, int],
) -> TrainingReport:
    """Assemble the :class:`TrainingReport` of a run.

    Parameters
    ----------
    method : str
        Trainer name.
    seed : int
        Training seed.
    results : sequence of PartResult
        Per part, from :func:`train_parts`.
    elapsed : float
        Training time [s].
    losses : (sequence of float, sequence of float or None)
        Per part, final training and validation MSE (scaled units); None without a
        validation split.
    rms : (numpy.ndarray, numpy.ndarray or None)
        Final training and validation RMS error per output, physical units.
    sizes : (int, int)
        Number of training and validation samples.
    """
    train_losses, validation_losses = losses
    train_rms, validation_rms = rms
    iterations = [result.iterations for result in results]
    return TrainingReport(
        method=method,
        train_loss=float(np.mean(train_losses)),
        validation_loss=None if validation_losses is None else float(np.mean(validation_losses)),
        train_time=elapsed,
        iterations=max(iterations),
        iterations_per_output=tuple(iterations),
        train_rms=train_rms,
        validation_rms=validation_rms,
        stop_reasons=tuple(result.reason for result in results),
        seed=int(seed),
        n_train=int(sizes[0]),
        n_validation=int(sizes[1]),
        train_history=tuple(np.array(result.train_history) for result in results),
        validation_history=tuple(np.array(result.validation_history) for result in results),
    )


def training_info(report: TrainingReport, model_seed: int) -> dict[str, Any]:
    """The JSON-ready description of a run that a model keeps as ``training_info``."""
    return {
        "method": report.method,
        "seed": report.seed,
        "model_seed": model_seed,
        "train_loss": report.train_loss,
        "validation_loss": report.validation_loss,
        "iterations": list(report.iterations_per_output),
        "train_rms": report.train_rms.tolist(),
        "validation_rms": None if report.validation_rms is None else report.validation_rms.tolist(),
        "n_train": report.n_train,
        "n_validation": report.n_validation,
        "train_time_s": report.train_time,
    }
