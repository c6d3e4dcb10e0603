"""Logging the protocol's results to the experiment loggers: tables as wandb.Table and figures as
images where a WandbLogger is configured; AQ and RQ as metrics for every logger."""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path

from lightning.pytorch.loggers import Logger, WandbLogger

from continual_slam.evaluation.protocol.report import Table

FIGURES = ("retention_trajectory", "retention_error")


def score_metrics(scores: Mapping[str, Mapping | None]) -> dict[str, float]:
    """{"protocol/<strategy>/aq_trans": value, ...} for every strategy with scores."""
    return {
        f"protocol/{strategy}/{name}": float(value)
        for strategy, values in scores.items()
        if values is not None
        for name, value in values.items()
    }


def publish_results(
    loggers: list[Logger],
    tables: Mapping[str, Table],
    scores: Mapping[str, Mapping | None],
    figures_dir: Path,
) -> None:
    metrics = score_metrics(scores)
    for logger in loggers:
        if isinstance(logger, WandbLogger):
            for name, table in tables.items():
                logger.log_table(key=f"protocol/{name}", columns=table.columns, data=table.rows)
            for name in FIGURES:
                logger.log_image(key=f"protocol/{name}", images=[str(figures_dir / f"{name}.png")])
        if metrics:
            logger.log_metrics(metrics)
        logger.finalize("success")
        if isinstance(logger, WandbLogger):
            logger.experiment.finish()  # else the offline run is cut off at interpreter exit
