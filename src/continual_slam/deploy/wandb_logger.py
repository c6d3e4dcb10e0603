"""Lightning's W&B logger, minus one argument that only makes wandb warn."""

from __future__ import annotations

from lightning.pytorch.loggers import WandbLogger as LightningWandbLogger


class WandbLogger(LightningWandbLogger):
    """`lightning.pytorch.loggers.WandbLogger` (same arguments) that does not pass `anonymous`.

    Lightning always hands `anonymous=None` to `wandb.init`, and wandb 0.31 then prints "The
    anonymous setting has no effect and will be removed" on every run.
    """

    def __init__(self, *args, **kwargs) -> None:
        super().__init__(*args, **kwargs)
        self._wandb_init.pop("anonymous", None)
