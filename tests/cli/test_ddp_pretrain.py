"""Pre-training scales out through Lightning's DDP: two CPU processes (gloo) through train.py
end with the same weights, and only global rank zero writes the weights and the logger's files."""

from __future__ import annotations

import os
import socket
import subprocess
import sys
from pathlib import Path

import lightning as L
import pytest
import torch

from continual_slam.networks import DepthNet, PoseNet
from continual_slam.networks.checkpoints import load_weights

#: BatchNorm statistics are buffers: DDP copies rank 0's to every rank at the start of each
#: forward pass, and each rank then updates them from its own batch, so after the last step they
#: differ between ranks (SyncBatchNorm, which would keep them equal, needs a GPU).
PER_RANK_SUFFIXES = (".running_mean", ".running_var")


class SaveRankWeights(L.Callback):
    """Writes this rank's module state_dict to `dirpath/{initial,final}_rank{R}.pt` when
    fitting starts (after DDP's broadcast from rank 0) and when it ends."""

    def __init__(self, dirpath: str) -> None:
        self.dirpath = Path(dirpath)

    def _save(self, trainer: L.Trainer, module: L.LightningModule, moment: str) -> None:
        self.dirpath.mkdir(parents=True, exist_ok=True)
        state = {key: value.detach().clone() for key, value in module.state_dict().items()}
        torch.save(state, self.dirpath / f"{moment}_rank{trainer.global_rank}.pt")

    def on_fit_start(self, trainer: L.Trainer, pl_module: L.LightningModule) -> None:
        self._save(trainer, pl_module, "initial")

    def on_fit_end(self, trainer: L.Trainer, pl_module: L.LightningModule) -> None:
        self._save(trainer, pl_module, "final")


#: importable in train.py's processes, whose sys.path starts at the repository root
CALLBACK = "tests.cli.test_ddp_pretrain.SaveRankWeights"


#: two optimiser steps of batch 2 per rank on the smoke experiment's 32x96 toy scenes
TINY = [
    "--config-name",
    "pretrain",
    "experiment=smoke",
    "data.batch_size=2",
    "trainer.max_steps=2",
    "logger=csv",
    "log_images_every_n_steps=1",  # image files are written outside the logger's own calls
    "trainer.strategy=ddp",
    "trainer.accelerator=cpu",
    "trainer.enable_progress_bar=false",
]
ENV = {**os.environ, "HYDRA_FULL_ERROR": "1", "OMP_NUM_THREADS": "1"}


def _command(ranks_dir: Path, *overrides: str) -> list[str]:
    return [
        sys.executable,
        "train.py",
        *TINY,
        f"+trainer.callbacks.rank_weights._target_={CALLBACK}",
        f"+trainer.callbacks.rank_weights.dirpath={ranks_dir}",
        *overrides,
    ]


def _load(path: Path) -> dict[str, torch.Tensor]:
    return torch.load(path, map_location="cpu", weights_only=True)


def _assert_ranks_agree_and_trained(ranks_dir: Path, weights: Path) -> None:
    """Both ranks' final state_dicts are equal (but for BatchNorm statistics), every trained
    tensor moved from its initial value, and `weights` (rank 0's weights.pt) holds rank 0's."""
    initial = [_load(ranks_dir / f"initial_rank{rank}.pt") for rank in (0, 1)]
    final = [_load(ranks_dir / f"final_rank{rank}.pt") for rank in (0, 1)]
    assert final[0].keys() == final[1].keys() == initial[0].keys()
    for key in final[0]:
        assert torch.equal(initial[0][key], initial[1][key]), f"{key} differs at the start"
        if not key.endswith(PER_RANK_SUFFIXES):
            assert torch.equal(final[0][key], final[1][key]), f"{key} differs between ranks"
    trained = [key for key, value in final[0].items() if value.is_floating_point()]
    trained = [key for key in trained if not key.endswith(PER_RANK_SUFFIXES)]
    unchanged = [key for key in trained if torch.equal(initial[0][key], final[0][key])]
    assert trained and not unchanged, f"not trained: {unchanged}"

    depth_net, pose_net = DepthNet(), PoseNet()
    assert load_weights(weights, depth_net, pose_net)["global_step"] == 2
    for prefix, net in (("depth_net.", depth_net), ("pose_net.", pose_net)):
        for key, value in net.state_dict().items():
            assert torch.equal(value, final[0][prefix + key]), f"{weights.name}: {prefix}{key}"


def _free_port() -> int:
    with socket.socket() as probe:
        probe.bind(("127.0.0.1", 0))
        return probe.getsockname()[1]


def test_two_process_ddp_pretraining_ends_with_the_same_weights_on_both_ranks(repo_root, tmp_path):
    run_dir, ranks_dir = tmp_path / "run", tmp_path / "ranks"
    command = _command(ranks_dir, "trainer.devices=2", f"hydra.run.dir={run_dir}")
    result = subprocess.run(
        command, cwd=repo_root, capture_output=True, text=True, timeout=240, env=ENV
    )
    assert result.returncode == 0, result.stderr[-4000:]
    _assert_ranks_agree_and_trained(ranks_dir, run_dir / "weights.pt")
    assert sorted(p.relative_to(tmp_path) for p in tmp_path.rglob(".hydra")) == [
        Path("run/.hydra")
    ], "more than one Hydra output folder"
    assert (run_dir / "train_ddp_process_1.log").is_file(), "rank 1 did not use rank 0's folder"
    assert [p.name for p in (run_dir / "csv").iterdir()] == ["version_0"], "one logger directory"
    assert list((run_dir / "csv" / "version_0" / "images").glob("*.png"))


@pytest.mark.slow
def test_two_nodes_on_loopback_leave_the_weights_and_logs_to_global_rank_zero(repo_root, tmp_path):
    """Lightning's multi-node set-up (MASTER_ADDR, MASTER_PORT, NODE_RANK on each node), one
    process per "node", both on this machine, each node in its own Hydra folder."""
    port, ranks_dir = _free_port(), tmp_path / "ranks"
    nodes = []
    for node in (0, 1):
        env = {**ENV, "MASTER_ADDR": "127.0.0.1", "MASTER_PORT": str(port), "NODE_RANK": str(node)}
        command = _command(
            ranks_dir,
            "trainer.devices=1",
            "trainer.num_nodes=2",
            f"hydra.run.dir={tmp_path / f'node{node}'}",
        )
        with (tmp_path / f"node{node}.out").open("w") as output:  # a full pipe would block
            nodes.append(
                subprocess.Popen(
                    command, cwd=repo_root, env=env, stdout=output, stderr=subprocess.STDOUT
                )
            )
    try:
        for node, process in enumerate(nodes):
            process.wait(timeout=300)
            output = (tmp_path / f"node{node}.out").read_text()
            assert process.returncode == 0, f"node {node}: {output[-4000:]}"
    finally:
        for process in nodes:
            if process.poll() is None:
                process.kill()
    _assert_ranks_agree_and_trained(ranks_dir, tmp_path / "node0" / "weights.pt")
    assert (tmp_path / "node0" / "csv" / "version_0" / "metrics.csv").is_file()
    node1 = sorted(p.name for p in (tmp_path / "node1").iterdir())
    assert node1 == [".hydra", "train.log"], f"node 1 wrote {node1}"
