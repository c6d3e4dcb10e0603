"""Continual SLAM entry point: `python train.py [group=option ...]` (Hydra, conf/train.yaml).

Pre-training: `python train.py --config-name pretrain`.
"""

import hydra
from omegaconf import DictConfig


@hydra.main(version_base="1.3", config_path="conf", config_name="train")
def main(cfg: DictConfig) -> None:
    from continual_slam.cli.train import run

    run(cfg)


if __name__ == "__main__":
    main()
