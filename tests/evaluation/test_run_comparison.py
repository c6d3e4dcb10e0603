"""Two variants of a run compared over paired replicates (evaluation.run_comparison)."""

import json

import pytest

from continual_slam.evaluation.run_comparison import comparison_table


def write_run(folder, values):
    folder.mkdir(parents=True)
    scenes = [{"scene": name, "ate_percent_of_path": v} for name, v in values.items()]
    (folder / "summary.json").write_text(json.dumps({"scenes": scenes}))
    return folder


def test_a_known_paired_difference(tmp_path):
    on = [write_run(tmp_path / f"on{r}", {"k1": v, "r1": 5.0}) for r, v in enumerate([10, 12, 14])]
    off = [write_run(tmp_path / f"off{r}", {"k1": v, "r1": 5.0}) for r, v in enumerate([8, 9, 10])]
    table = comparison_table({"on": on, "off": off})
    k1, r1 = table["rows"]
    # differences -2, -3, -4: mean -3, std 1, t(0.975, 2) = 4.303 -> -3 +- 2.48
    assert k1 == ["k1", "12.0 ± 2.0 (10.0, 12.0, 14.0)", "9.0 ± 1.0 (8.0, 9.0, 10.0)", "-3.0",
                  "[-5.5, -0.5]", "3/3"]  # fmt: skip
    assert r1[3:] == ["+0.0", "[+0.0, +0.0]", "0/3"]
    assert table["columns"][3] == "off - on"


def test_one_replicate_is_labelled_and_has_no_interval(tmp_path):
    table = comparison_table(
        {"a": [write_run(tmp_path / "a", {"s": 3.0})], "b": [write_run(tmp_path / "b", {"s": 1.0})]}
    )
    assert table["rows"][0][1:] == ["3.0 (1 run)", "1.0 (1 run)", "-2.0", "--", "1/1"]


def test_mismatched_runs_are_refused_naming_the_folder(tmp_path):
    a = write_run(tmp_path / "a", {"s": 1.0})
    b = write_run(tmp_path / "b", {"t": 1.0})
    with pytest.raises(ValueError, match="b: scenes"):
        comparison_table({"a": [a], "b": [b]})
    with pytest.raises(ValueError, match="same number"):
        comparison_table({"a": [a], "b": [a, a]})
    with pytest.raises(FileNotFoundError, match="missing"):
        comparison_table({"a": [a], "b": [tmp_path / "missing"]})
