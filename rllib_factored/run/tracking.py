"""Experiment tracking beside Tune's own results: MLflow and W&B, each trial one run (``--mlflow``, ``--wandb``)."""

from __future__ import annotations

import os
from pathlib import Path

from rllib_factored.run.experiment import Experiment, run_path


def tracking(experiment: Experiment) -> list:
    """Tune's MLflow and W&B loggers where the experiment asks for them (``--mlflow``, ``--wandb``): each trial one
    run, its config as params and every result's numbers as metrics, in the experiment (group) of the same name."""
    callbacks = []
    if experiment.mlflow is not None:
        from ray.air.integrations.mlflow import MLflowLoggerCallback

        callbacks.append(MLflowLoggerCallback(tracking_uri=experiment.mlflow, experiment_name=experiment.name))
    if experiment.wandb is not None:  # W&B's own settings decide online or offline (WANDB_MODE, wandb login)
        from ray.air.integrations.wandb import WandbLoggerCallback

        callbacks.append(WandbLoggerCallback(project=experiment.wandb, group=experiment.name,
                                             dir=os.path.dirname(run_path(experiment))))
    return callbacks


def wandb_project(value: str, experiment: Experiment) -> str:
    """``--wandb``'s project (the experiment's name where none is given), once W&B can log: with an API key
    (``wandb login``, ``WANDB_API_KEY``), or to local files with ``WANDB_MODE=offline`` (``wandb sync`` uploads
    them later)."""
    try:
        import wandb
    except ImportError as e:
        raise ValueError(f"--wandb needs W&B ({e}): pip install 'rllib-factored[tracking]'") from None
    if os.environ.get("WANDB_MODE") not in ("offline", "disabled") and not wandb.login(prompt=False, verify=False):
        raise ValueError("--wandb: W&B has no API key here (wandb login, or WANDB_API_KEY); or set "
                         "WANDB_MODE=offline to log to local files beside the results (wandb sync uploads them)")
    return value or experiment.name


def mlflow_uri(value: str, experiment: Experiment) -> str:
    """``--mlflow``'s tracking URI: as given, or (``--mlflow`` alone) an SQLite store beside the run's results
    (``mlflow.db``; MLflow 3 refuses its old file store)."""
    try:
        import mlflow  # noqa: F401
        if not value:
            import alembic  # noqa: F401  (MLflow's SQLite store)
            import sqlalchemy  # noqa: F401
    except ImportError as e:
        raise ValueError(f"--mlflow needs MLflow and, for its local SQLite store, SQLAlchemy and Alembic ({e}): "
                         f"pip install 'rllib-factored[tracking]'") from None
    if value:
        return value
    return f"sqlite:///{Path(os.path.dirname(run_path(experiment)), 'mlflow.db')}"
