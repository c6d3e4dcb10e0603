"""protocol.json through ProtocolResult: the committed runs read and write back unchanged, and
a file of another schema version, with a missing or an unknown key is refused by name."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from tests.evaluation.support import protocol_content

from continual_slam.errors import InputFileError
from continual_slam.evaluation.protocol.render import add_result
from continual_slam.evaluation.protocol.result import PROTOCOL_FORMAT, READ_FORMATS, ProtocolResult

RESULTS = Path(__file__).resolve().parents[2] / "docs" / "results"
COMMITTED = sorted(RESULTS.glob("*/protocol.json"))


@pytest.mark.parametrize("path", COMMITTED, ids=[p.parent.name for p in COMMITTED])
def test_every_committed_protocol_json_reads_and_writes_back_the_same_content(path, tmp_path):
    result = ProtocolResult.read(path)
    assert result.format in READ_FORMATS and result.replicates
    result.write(tmp_path / "protocol.json")
    # files from before the depth-forgetting section read it as None
    original = {"depth_forgetting": None, **json.loads(path.read_text())}
    assert json.loads((tmp_path / "protocol.json").read_text()) == original


def _written(tmp_path: Path, content) -> Path:
    path = tmp_path / "protocol.json"
    path.write_text(json.dumps(content))
    return path


def test_format_2_reads_without_the_whole_runs_time_and_writes_back_as_format_2(tmp_path):
    content = protocol_content(format=2)
    for key in ("pretraining_seconds", "compute_seconds", "elapsed_seconds"):
        del content[key]
    result = ProtocolResult.read(_written(tmp_path, content))
    assert result.compute_seconds is None and result.pretraining_seconds is None
    result.write(tmp_path / "again.json")
    assert json.loads((tmp_path / "again.json").read_text()) == content
    with pytest.raises(InputFileError, match=r"format 2 has no compute_seconds"):
        ProtocolResult.read(_written(tmp_path, {**content, "compute_seconds": 1.0}))


def test_format_3_reads_without_the_elapsed_time_and_writes_back_as_format_3(tmp_path):
    content = protocol_content(format=3)
    del content["elapsed_seconds"]
    result = ProtocolResult.read(_written(tmp_path, content))
    assert result.elapsed_seconds is None and result.compute_seconds == 3.0
    result.write(tmp_path / "again.json")
    assert json.loads((tmp_path / "again.json").read_text()) == content
    with pytest.raises(InputFileError, match=r"format 3 has no elapsed_seconds"):
        ProtocolResult.read(_written(tmp_path, {**content, "elapsed_seconds": 1.0}))


def test_another_schema_version_is_refused_naming_the_file(tmp_path):
    for version in (None, 1, PROTOCOL_FORMAT + 1):
        content = protocol_content()
        if version is None:
            del content["format"]
        else:
            content["format"] = version
        path = _written(tmp_path, content)
        with pytest.raises(InputFileError, match=rf"{path}: protocol result format {version}"):
            ProtocolResult.read(path)


def test_a_missing_or_unknown_key_is_refused_naming_it(tmp_path):
    content = protocol_content()
    del content["strategies"]
    with pytest.raises(InputFileError, match=r"protocol.json: missing strategies"):
        ProtocolResult.read(_written(tmp_path, content))
    with pytest.raises(InputFileError, match=r"protocol.json: unknown scores"):
        ProtocolResult.read(_written(tmp_path, {**protocol_content(), "scores": {}}))
    replicate = {"replicate": 0, "seed": 0, "scenes": {}, "errors": {}, "scores": {}}
    with pytest.raises(InputFileError, match=r"replicates\[0\]: missing figures, pretrained_"):
        ProtocolResult.read(_written(tmp_path, protocol_content(replicates=[replicate])))
    (tmp_path / "broken.json").write_text("{")
    with pytest.raises(InputFileError, match=r"broken.json: not valid JSON"):
        ProtocolResult.read(tmp_path / "broken.json")
    with pytest.raises(InputFileError, match=r"a JSON object is expected"):
        ProtocolResult.read(_written(tmp_path, [1, 2]))


def test_a_replicate_without_the_ablation_writes_no_ablation_rows():
    replicate = {
        "replicate": 0,
        "seed": 0,
        "scenes": {},
        "pretrained_weights": None,
        "errors": {},
        "scores": {},
        "figures": {},
    }
    result = ProtocolResult.from_dict(protocol_content(replicates=[replicate]))
    assert result.to_dict()["replicates"] == [replicate]
    with_rows = ProtocolResult.from_dict(
        protocol_content(replicates=[{**replicate, "ablation_rows": []}])
    )
    assert with_rows.to_dict()["replicates"][0]["ablation_rows"] == []


def test_results_add_refuses_a_protocol_json_of_another_version_before_copying(tmp_path):
    run_dir = tmp_path / "run"
    run_dir.mkdir()
    _written(run_dir, {**protocol_content(), "format": 1})
    with pytest.raises(InputFileError, match="protocol result format 1"):
        add_result(run_dir, tmp_path / "results" / "old")
    assert not (tmp_path / "results").exists()
