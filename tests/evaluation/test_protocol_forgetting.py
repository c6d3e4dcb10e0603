"""Depth forgetting in the protocol: the longest stream's accuracy matrix assembled from its
chain of runs, BWT / FWT per replicate and their statistics, the table."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from tests.evaluation.support import protocol_content

from continual_slam.deploy import protocol as runner
from continual_slam.evaluation.protocol.forgetting import (
    assemble_stream,
    forgetting_section,
    kept_learner,
)
from continual_slam.evaluation.protocol.plan import (
    PlannedRun,
    longest_stream,
    plan_runs,
    protocol_streams,
    run_chain,
)
from continual_slam.evaluation.protocol.report import (
    build_tables,
    depth_forgetting_table,
    depth_matrix_table,
)
from continual_slam.evaluation.protocol.result import ProtocolResult

ENVIRONMENTS = ["pre", "A", "B"]
STREAM = ("c", "a", "b", "a")  # a: environment A, b: B; c: pre-training on "pre"
# abs rel of the stream c -> a -> b -> a (rows start, a, b, a; columns pre, A, B)
ABS_REL = np.array(
    [
        [0.10, 0.20, 0.30],
        [0.12, 0.15, 0.28],
        [0.13, 0.18, 0.22],
        [0.14, 0.14, 0.25],
    ]
)
ROW_ENVIRONMENTS = [["pre"], ["A"], ["B"], ["A"]]
# BWT: pre (last trained at row 0) 0.14 - 0.10, B (row 2) 0.25 - 0.22; A is trained in the last row
# FWT: B (first deployed at row 2) 0.28 - 0.30; A is deployed first at row 1
BWT, FWT = (0.04 + 0.03) / 2, -0.02


def _matrix(replicate: int, scale: float = 1.0) -> np.ndarray:
    """ABS_REL, replicate r changing BWT by +0.005 r and FWT by -0.01 r."""
    matrix = ABS_REL.copy()
    matrix[3, 0] += 0.01 * replicate
    matrix[1, 2] -= 0.01 * replicate
    return scale * matrix


def _scores(row: np.ndarray) -> dict:
    return {
        environment: {
            "depth_abs_rel": float(value),
            "depth_a1": 1.0 - float(value),
            "depth_median_scaled_abs_rel": float(value) / 2,
            "depth_median_scaled_a1": 1.0 - float(value) / 2,
            "depth_frames_scored": 3,
        }
        for environment, value in zip(ENVIRONMENTS, row, strict=True)
    }


def _section(rows: list[tuple[str, list[str], dict[str, np.ndarray]]]) -> dict:
    """A summary.json `depth_forgetting` with these (after, trained, {learner: abs rel row})."""
    return {
        "environments": ENVIRONMENTS,
        "rows": [
            {
                "after": after,
                "trained": trained,
                "scores": {k: _scores(v) for k, v in rows_.items()},
            }
            for after, trained, rows_ in rows
        ],
        "learners": {},  # the run's own matrices and transfers: not used by the assembly
    }


def _chain(matrices: dict[str, np.ndarray]) -> list[dict]:
    """The two runs of c -> a -> b -> a: c -> a, then (from its state) b, a. The second run's
    start row scores the first run's final networks; here it is set far off, so that a test sees
    it is left out."""
    first = _section(
        [
            ("start", ["pre"], {k: m[0] for k, m in matrices.items()}),
            ("00_A_a", ["A"], {k: m[1] for k, m in matrices.items()}),
        ]
    )
    second = _section(
        [
            ("start", ["pre", "A"], {k: m[1] + 0.5 for k, m in matrices.items()}),
            ("00_B_b", ["B"], {k: m[2] for k, m in matrices.items()}),
            ("01_A_a", ["A"], {k: m[3] for k, m in matrices.items()}),
        ]
    )
    return [first, second]


def _dual(replicate: int) -> dict[str, np.ndarray]:
    return {"generalizer": _matrix(replicate), "expert": _matrix(replicate, 2.0)}


def test_the_longest_stream_is_the_paper_order_and_its_runs_chain_from_the_root():
    environment = {"k1": "kitti", "k2": "kitti", "r1": "robotcar", "r2": "robotcar"}
    streams = protocol_streams("c", ["k1", "r1"], ["k1", "r1", "k2", "r2"], environment)
    main = [stream for stream, _ in streams.table_streams] + [("c", "k1", "r1", "k2")]
    longest = longest_stream(main)
    assert longest == ("c", "k1", "r1", "k2", "r2")
    runs = plan_runs(main)
    assert run_chain(runs, longest) == [
        PlannedRun(("c",), ("k1",)),
        PlannedRun(("c", "k1"), ("r1",)),
        PlannedRun(("c", "k1", "r1"), ("k2", "r2")),
    ]
    # a stream ending inside a run: that run is the chain's last
    assert run_chain(runs, ("c", "k1", "r1", "k2"))[-1] == PlannedRun(
        ("c", "k1", "r1"), ("k2", "r2")
    )
    with pytest.raises(ValueError, match="no planned run continues c -> k1"):
        run_chain(runs, ("c", "k1", "k1"))


def test_the_chain_of_runs_assembles_into_the_streams_matrix_and_its_transfers():
    sections = _chain(_dual(0))
    assembled = assemble_stream(sections, ["run/a", "run/a-b-a"], scenes=3)
    assert assembled["runs"] == ["run/a", "run/a-b-a"]
    assert assembled["after"] == ["start", "00_A_a", "00_B_b", "01_A_a"]
    assert assembled["row_environments"] == ROW_ENVIRONMENTS
    assert assembled["environments"] == ENVIRONMENTS
    generalizer = assembled["learners"]["generalizer"]
    np.testing.assert_allclose(generalizer["abs_rel"]["matrix"], ABS_REL)
    np.testing.assert_allclose(generalizer["a1"]["matrix"], 1.0 - ABS_REL)
    np.testing.assert_allclose(generalizer["median_scaled_abs_rel"]["matrix"], ABS_REL / 2)
    assert generalizer["abs_rel"]["bwt"] == pytest.approx(BWT)
    assert generalizer["abs_rel"]["fwt"] == pytest.approx(FWT)
    assert generalizer["a1"]["bwt"] == pytest.approx(-BWT)  # a1 = 1 - abs rel here
    assert generalizer["a1"]["fwt"] == pytest.approx(-FWT)
    assert assembled["learners"]["expert"]["abs_rel"]["bwt"] == pytest.approx(2 * BWT)
    # a stream ending before the chain's last run does: its rows beyond are left out
    shorter = assemble_stream(sections, ["run/a", "run/a-b-a"], scenes=2)
    np.testing.assert_allclose(shorter["learners"]["generalizer"]["abs_rel"]["matrix"], ABS_REL[:3])
    with pytest.raises(ValueError, match="hold 4 depth-forgetting rows, the stream needs 5"):
        assemble_stream(sections, ["run/a", "run/a-b-a"], scenes=4)
    other = {**sections[1], "environments": ["pre", "A"]}
    with pytest.raises(ValueError, match="run/a-b-a: held-out environments"):
        assemble_stream([sections[0], other], ["run/a", "run/a-b-a"], scenes=3)


def test_three_replicates_give_each_transfer_per_run_with_mean_std_and_interval():
    def single(replicate: int, scale: float) -> dict:
        chain = _chain({"network": _matrix(replicate, scale)})
        return assemble_stream(chain, [f"r{replicate}/a", f"r{replicate}/a-b-a"], scenes=3)

    per_replicate = [
        {
            "dual": assemble_stream(_chain(_dual(r)), [f"r{r}/a", f"r{r}/a-b-a"], scenes=3),
            "expert": single(r, 3.0),
            "fixed": None if r == 2 else single(0, 0.0),  # replicate 2: no held-out scenes
        }
        for r in range(3)
    ]
    section = forgetting_section(STREAM, ["dual", "expert", "fixed"], per_replicate, [0, 1, 2])
    assert section["stream"] == list(STREAM) and section["rows"] == ["start", "a", "b", "a"]
    assert section["environments"] == ENVIRONMENTS and section["replicates"] == [0, 1, 2]
    dual = section["strategies"]["dual"]
    assert dual["kept_learner"] == "generalizer"
    assert dual["runs"][1] == ["r1/a", "r1/a-b-a"]
    assert dual["row_environments"] == [ROW_ENVIRONMENTS] * 3
    abs_rel = dual["learners"]["generalizer"]["abs_rel"]
    for r in range(3):
        np.testing.assert_allclose(abs_rel["matrices"][r], _matrix(r))
    bwt = [BWT + 0.005 * r for r in range(3)]  # 0.035, 0.040, 0.045
    assert abs_rel["bwt"]["values"] == pytest.approx(bwt)
    assert abs_rel["bwt"]["n"] == 3
    assert abs_rel["bwt"]["mean"] == pytest.approx(0.04)
    assert abs_rel["bwt"]["std"] == pytest.approx(0.005)
    half = 4.302653 * 0.005 / math.sqrt(3)  # t_{0.975, 2} s / sqrt(n)
    assert abs_rel["bwt"]["ci95"] == pytest.approx([0.04 - half, 0.04 + half])
    assert abs_rel["fwt"]["values"] == pytest.approx([-0.02, -0.03, -0.04])
    assert abs_rel["fwt"]["std"] == pytest.approx(0.01)
    last = abs_rel["last_row"]
    assert last["pre"]["values"] == pytest.approx([0.14, 0.15, 0.16])
    assert last["B"]["mean"] == pytest.approx(0.25) and last["B"]["std"] == pytest.approx(0.0)
    assert dual["learners"]["expert"]["a1"]["bwt"]["mean"] == pytest.approx(-0.08)
    fixed = section["strategies"]["fixed"]
    assert fixed["kept_learner"] == "network" and fixed["runs"][2] is None
    assert fixed["learners"]["network"]["abs_rel"]["bwt"]["values"] == [0.0, 0.0, None]
    assert fixed["learners"]["network"]["abs_rel"]["matrices"][2] is None

    table = depth_forgetting_table(section, non_adapting=["fixed"])
    markdown = table.to_markdown(heading=False)
    assert markdown.splitlines()[0].startswith(
        "| Strategy | Learner | BWT abs rel | BWT abs rel 95 % CI | BWT abs rel per run | FWT"
    )
    # lower abs rel BWT is better: dual's 0.040 beats expert's 0.120; fixed is not ranked
    assert "| dual | generalizer | **0.040 ± 0.005** | [0.028, 0.052] | 0.035, 0.040, 0.045 |" in (
        markdown
    )
    assert "| expert | network | _0.120 ± 0.015_ |" in markdown
    assert "| fixed | network | 0.000 ± 0.000 (2 of 3) |" in markdown
    assert markdown.splitlines()[0].endswith("| pre abs rel | A abs rel | B abs rel |")
    assert "fixed: no adaptation" in markdown and "3 runs (replicates)" in markdown
    csv_rows = table.to_csv().splitlines()
    assert csv_rows[0].startswith("Replicate,Strategy,Learner,BWT abs rel,FWT abs rel,BWT a1")
    assert len(csv_rows) == 1 + 3 * 3
    assert csv_rows[1].startswith("0,dual,generalizer,0.035")

    matrix = depth_matrix_table(section).to_markdown(heading=False).splitlines()
    assert matrix[0] == (
        "| Strategy | Learner | After | pre abs rel | A abs rel | B abs rel "
        "| pre a1 | A a1 | B a1 |"
    )
    assert [line.split(" | ")[:3] for line in matrix[2:14:4]] == [
        ["| dual", "generalizer", "start"],
        ["| expert", "network", "start"],
        ["| fixed", "network", "start"],
    ]
    # row k, column e: the mean over the replicates of every replicate's matrix[k][e]
    for k, row in enumerate(matrix[2:6]):
        cells = row.strip("| ").split(" | ")[3:6]
        means = np.mean([_matrix(r)[k] for r in range(3)], axis=0)
        assert [cell.split(" ± ")[0] for cell in cells] == [f"{m:.3f}" for m in means]
    assert "(2 of 3)" in matrix[10]  # fixed: replicate 2 scored no held-out depth
    assert "*" not in "\n".join(matrix)  # stages of one stream: nothing ranked


def test_without_held_out_scenes_the_protocol_has_no_depth_forgetting(tmp_path):
    with_rows, without = tmp_path / "a", tmp_path / "a-b-a"
    for folder, summary in (
        (with_rows, {"scenes": [], "depth_forgetting": _chain(_dual(0))[0]}),
        (without, {"scenes": []}),
    ):
        folder.mkdir()
        (folder / "summary.json").write_text(json.dumps(summary))
    assert runner._stream_forgetting([with_rows, without], STREAM) is None
    single = runner._stream_forgetting([with_rows], ("c", "a"))
    assert single["runs"] == [str(with_rows)] and len(single["after"]) == 2
    assert forgetting_section(STREAM, ["dual"], [{"dual": None}, {"dual": None}], [0, 1]) is None
    result = ProtocolResult.from_dict(protocol_content(depth_forgetting=None))
    assert not {"depth_forgetting", "depth_matrix"} & set(build_tables(result))


def test_the_kept_learner_is_the_generalizer_where_there_is_one():
    assert kept_learner(["generalizer", "expert"]) == "generalizer"
    assert kept_learner(["expert", "generalizer"]) == "generalizer"
    assert kept_learner(["network"]) == "network"
