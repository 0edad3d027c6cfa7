"""Studies built on the library: the thesis's chapter 5, Monte Carlo robustness, sweeps.

A sweep (:class:`Sweep` of closed-loop runs, or :class:`TrainingSweep` of network
trainings, from a TOML file: :func:`load_spec`) runs on an executor (:class:`ThreadExecutor`,
the zero-set-up default, or :class:`DaskExecutor`: worker processes or a cluster) and
streams its rows into a Parquet dataset (:class:`SweepStore`).
"""

from .executors import DaskExecutor, SchedulerUnreachable, ThreadExecutor
from .parquet_store import SweepStore, read_sweep
from .reproduction import Reproduction, Row
from .robustness import SWEEPABLE_LAWS, mass_error_sweep, robustness_sweeps
from .sweep import SweepReport, run_sweep
from .sweep_ranking import Robustness, robustness_summary, sweep_summary
from .sweep_spec import SWEEP_LAWS, NetworkFile, RunParameters, Sweep, TrajectorySpec
from .sweep_tasks import load_spec
from .sweep_training import TrainingRun, TrainingSweep, training_recipes
from .thesis import reproduce

__all__ = [
    "SWEEPABLE_LAWS",
    "SWEEP_LAWS",
    "DaskExecutor",
    "NetworkFile",
    "Reproduction",
    "Robustness",
    "Row",
    "RunParameters",
    "SchedulerUnreachable",
    "Sweep",
    "SweepReport",
    "SweepStore",
    "ThreadExecutor",
    "TrainingRun",
    "TrainingSweep",
    "TrajectorySpec",
    "load_spec",
    "mass_error_sweep",
    "read_sweep",
    "reproduce",
    "robustness_summary",
    "robustness_sweeps",
    "run_sweep",
    "sweep_summary",
    "training_recipes",
]
