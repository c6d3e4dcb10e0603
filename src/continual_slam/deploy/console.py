"""A quiet, informative console: what the jobs print besides the scene table.

Lightning, PyTorch and W&B print notices a user of this framework cannot act on; `quiet_console`
removes exactly those (each one named below, with why it does not apply), so that what remains
is the scene table, the progress bars and what the user must know. `SceneProgressBar` names the
scene and counts its frames instead of Lightning's `Epoch 0: 43/100`.
"""

from __future__ import annotations

import logging
import sys
import warnings

from lightning.pytorch.callbacks import TQDMProgressBar
from lightning.pytorch.callbacks.progress.tqdm_progress import Tqdm

#: (message regex, why it does not apply here)
IGNORED_WARNINGS = (
    (
        r".*isinstance\(treespec, LeafSpec\)` is deprecated",
        "inside Lightning's own _pytree helper, raised by torch's newer pytree API",
    ),
    (
        r"You defined a `validation_step` but have no `val_dataloader`",
        "the pre-training stage of train.py has no validation split by design",
    ),
    (
        r"Your `IterableDataset` has `__len__` defined",
        "SceneFrames shards its frames over the workers, so its length is exact",
    ),
)

#: loggers whose INFO lines are Lightning's set-up notices (accelerator, TPU, the litlogger
#: tip, "Seed set to", "Trainer.fit stopped"); their warnings still show
NOTICE_LOGGERS = (
    "lightning.pytorch.utilities.rank_zero",
    "lightning.fabric.utilities.rank_zero",
    "lightning.fabric.utilities.seed",
)


def quiet_console() -> None:
    """Silence the third-party notices listed in this module (idempotent)."""
    for message, _reason in IGNORED_WARNINGS:
        warnings.filterwarnings("ignore", message=message)
    for name in NOTICE_LOGGERS:
        logging.getLogger(name).setLevel(logging.WARNING)


class SceneProgressBar(TQDMProgressBar):
    """Lightning's progress bar, labelled with what is running (a scene, the pre-training).

    `label` is shown in place of "Epoch N" (followed by the epoch when there are several); the
    metrics column drops the logger's run id and shows counts as integers.
    """

    def __init__(self, label: str) -> None:
        super().__init__()
        self.label = label
        self.show_epoch = False

    def on_train_start(self, trainer, *args) -> None:
        self.show_epoch = trainer.max_epochs is None or trainer.max_epochs != 1
        super().on_train_start(trainer, *args)

    def init_train_tqdm(self) -> Tqdm:
        # Lightning's training bar (TQDMProgressBar.init_train_tqdm), with the label
        return _LabelledTqdm(
            self.label,
            self.show_epoch,
            position=2 * self.process_position,
            disable=self.is_disabled,
            leave=True,
            dynamic_ncols=True,
            file=sys.stdout,
            smoothing=0,
            bar_format=self.BAR_FORMAT,
        )

    def get_metrics(self, trainer, pl_module) -> dict:
        metrics = super().get_metrics(trainer, pl_module)
        metrics.pop("v_num", None)
        return {
            name: int(value) if isinstance(value, float) and value.is_integer() else value
            for name, value in metrics.items()
        }


class _LabelledTqdm(Tqdm):
    """A training bar that writes its label wherever Lightning writes "Epoch N"."""

    def __init__(self, label: str, show_epoch: bool, **kwargs) -> None:
        self.label, self.show_epoch = label, show_epoch
        super().__init__(desc=label, **kwargs)

    def set_description(self, desc: str | None = None, refresh: bool = True) -> None:
        text = f"{self.label}, {desc.lower()}" if desc and self.show_epoch else self.label
        super().set_description(text, refresh)
