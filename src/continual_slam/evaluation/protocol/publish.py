"""Logging the protocol's results to the experiment loggers: tables as wandb.Table and figures as
images where a WandbLogger is configured; AQ and RQ (mean over replicates) as metrics for every
logger."""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path

from lightning.pytorch.loggers import Logger, WandbLogger

from continual_slam.evaluation.protocol.figures import FIGURES
from continual_slam.evaluation.tables import Table


def score_metrics(scores: Mapping[str, Mapping]) -> dict[str, float]:
    """{"protocol/<strategy>/aq_trans": mean, ...} for every score with a mean; scores: the
    summary of protocol.json, {strategy: {name: {"mean": ..., ...}}}."""
    return {
        f"protocol/{strategy}/{name}": float(value["mean"])
        for strategy, values in scores.items()
        for name, value in values.items()
        if value["mean"] is not None
    }


def publish_results(
    loggers: list[Logger],
    tables: Mapping[str, Table],
    scores: Mapping[str, Mapping],
    figures_dir: Path,
) -> None:
    metrics = score_metrics(scores)
    for logger in loggers:
        if isinstance(logger, WandbLogger):
            for name, table in tables.items():
                rows = [
                    [table.cell_text(r, c, marked=False) for c in range(len(table.columns))]
                    for r in range(len(table.rows))
                ]
                logger.log_table(key=f"protocol/{name}", columns=table.columns, data=rows)
            for name in FIGURES:
                logger.log_image(key=f"protocol/{name}", images=[str(figures_dir / f"{name}.png")])
        if metrics:
            logger.log_metrics(metrics)
        logger.finalize("success")
        if isinstance(logger, WandbLogger):
            logger.experiment.finish()  # else the offline run is cut off at interpreter exit
