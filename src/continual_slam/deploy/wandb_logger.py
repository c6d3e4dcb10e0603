"""Lightning's W&B logger, offline unless WANDB_MODE says otherwise, minus one argument that
only makes wandb warn."""

from __future__ import annotations

import os
from collections.abc import Mapping

from lightning.pytorch.loggers import WandbLogger as LightningWandbLogger

#: WANDB_MODE values that keep a run on this machine (`wandb sync <run dir>` uploads it later)
OFFLINE_MODES = ("offline", "dryrun")


def wandb_offline(offline: bool | None, environment: Mapping[str, str] = os.environ) -> bool:
    """Whether the logger runs offline: `offline` when it is given (true / false), otherwise
    WANDB_MODE decides: unset, `offline` or `dryrun` -> offline; `online` (or `disabled`, which
    wandb itself then honours) -> not offline."""
    if offline is not None:
        return bool(offline)
    mode = environment.get("WANDB_MODE", "").strip().lower()
    return mode in ("", *OFFLINE_MODES)


class WandbLogger(LightningWandbLogger):
    """`lightning.pytorch.loggers.WandbLogger` (same arguments) whose `offline` defaults to
    None: WANDB_MODE decides (`wandb_offline`), offline when it is unset. Lightning forces
    WANDB_MODE=dryrun for an offline logger, so without this `WANDB_MODE=online` never uploads.

    It does not pass `anonymous` on: Lightning always hands `anonymous=None` to `wandb.init`,
    and wandb 0.31 then prints "The anonymous setting has no effect and will be removed" on
    every run.
    """

    def __init__(self, *args, offline: bool | None = None, **kwargs) -> None:
        super().__init__(*args, offline=wandb_offline(offline), **kwargs)
        self._wandb_init.pop("anonymous", None)
