"""experiment=protocol_real points the protocol runner at real datasets on disk."""

import pytest
from hydra.errors import InstantiationException
from hydra.utils import instantiate
from tests.testing.configs import compose_config

from continual_slam.evaluation.protocol.replicates import replicates, varies
from continual_slam.registry import DATASETS


def test_the_real_protocol_names_the_papers_scenes_and_refuses_missing_data(tmp_path):
    cfg = compose_config(
        "train",
        [
            "experiment=protocol_real",
            f"data_roots.kitti={tmp_path / 'kitti'}",
            f"data_roots.robotcar={tmp_path / 'robotcar'}",
            f"data_roots.cityscapes={tmp_path / 'cityscapes'}",
        ],
    )
    scenes = cfg.protocol.scenes
    assert (scenes.k1.sequence, scenes.k2.sequence) == ("09", "10")
    assert (scenes.r1.first_frame, scenes.r1.last_frame, scenes.r1.stride) == (1862, 5860, 2)
    assert (scenes.r2.first_frame, scenes.r2.last_frame) == (23212, 27210)
    assert list(cfg.protocol.segment_lengths_m) == [100, 200, 300, 400, 500, 600, 700, 800]
    # one recording per scene name: replicates would vary only the seed, on the same scenes
    assert cfg.protocol.replicates == 1 and varies(cfg.protocol) == "seed"
    cfg.protocol.replicates = 3
    three = replicates(cfg)
    assert [r.seed for r in three] == [cfg.seed, cfg.seed + 1, cfg.seed + 2]
    assert three[2].scene_cfgs == three[0].scene_cfgs and not three[2].overrides
    registered = {cls.__module__ + "." + cls.__name__ for _, cls in DATASETS.items()}
    for scene in [*scenes.values(), *cfg.stream.pretraining_scenes]:
        assert scene._target_ in registered
    for name, folder in (("k1", "kitti"), ("r1", "robotcar")):
        with pytest.raises(InstantiationException, match=f"DatasetFormatError.*{folder}"):
            instantiate(scenes[name])
