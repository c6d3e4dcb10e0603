"""protocol.replicate_scenes: what replicate r changes in each scene's config."""

import pytest
from omegaconf import OmegaConf

from continual_slam.evaluation.protocol.replicates import replicate_config, replicates, varies


def _cfg(table, count=2):
    return OmegaConf.create(
        {
            "seed": 7,
            "n": 12,
            "protocol": {
                "replicates": count,
                "replicate_scenes": table,
                "scenes": {
                    "a": {"_target_": "X", "scene": 0, "num_frames": "${n}"},
                    "b": {"_target_": "Y", "sequence": "09"},
                },
            },
        }
    )


def test_an_index_sets_the_scene_and_a_mapping_is_merged():
    cfg = _cfg([{"a": 0, "b": {}}, {"a": 5, "b": {"sequence": "10"}}])
    first, second = replicates(cfg)
    assert (first.seed, second.seed) == (7, 8)
    assert first.scene_cfgs["a"] == {"_target_": "X", "scene": 0, "num_frames": 12}
    assert second.scene_cfgs["a"]["scene"] == 5 and second.scene_cfgs["b"]["sequence"] == "10"
    assert second.overrides == {"a": {"scene": 5}, "b": {"sequence": "10"}}
    assert varies(cfg.protocol) == "scenes and seed"
    rep_cfg = replicate_config(cfg, second)
    assert rep_cfg.seed == 8 and rep_cfg.protocol.scenes.a.scene == 5
    assert cfg.seed == 7 and cfg.protocol.scenes.a.scene == 0  # the original is untouched


def test_an_empty_table_varies_only_the_seed():
    cfg = _cfg([], count=3)
    reps = replicates(cfg)
    assert [r.seed for r in reps] == [7, 8, 9] and varies(cfg.protocol) == "seed"
    assert all(r.scene_cfgs == reps[0].scene_cfgs and not r.overrides for r in reps)


@pytest.mark.parametrize(
    ("table", "count", "message"),
    [
        ([{"a": 0, "b": {}}], 2, "lists 1 replicates"),
        ([{"a": 0}, {"a": 1}], 2, r"missing \['b'\]"),
        ([{"a": 0, "b": {}, "c": 1}], 1, r"unknown \['c'\]"),
        ([{"a": "x", "b": {}}], 1, "a scene index or a mapping"),
    ],
)
def test_tables_that_do_not_fit_are_refused(table, count, message):
    with pytest.raises(ValueError, match=message):
        replicates(_cfg(table, count))
