"""`cslam results render`: docs' results tables generated from committed protocol.json files."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import pytest
from tests.evaluation.support import protocol_content

from continual_slam.cli.main import main
from continual_slam.evaluation.protocol.render import (
    default_markdown_files,
    render_files,
    run_duration,
)
from continual_slam.evaluation.protocol.replicates import summary_record

STRATEGIES = ["dual", "fixed"]
STREAMS = [(["c", "a"], "AQ"), (["c", "b"], "AQ"), (["c", "a", "b", "a"], "RQ")]


def _errors(t: float) -> dict:
    return {"t_err_percent": t, "r_err_deg_per_100m": 2 * t, "frames_used": 5}


def tiny_result(replicates: int = 2) -> dict:
    """A protocol.json as run_protocol writes it, with made-up numbers."""
    entries = []
    for r in range(replicates):
        scores = {
            "dual": {"aq_trans": 0.8 + 0.1 * r, "aq_rot": 0.9, "rq_trans": 0.01, "rq_rot": 0.002},
            "fixed": {"aq_trans": 0.5, "aq_rot": 0.95 - 0.1 * r, "rq_trans": 0.0, "rq_rot": 0.0},
        }
        errors = {
            s: {
                " -> ".join(stream): _errors(1.5 + i + r + 10 * k)
                for i, (stream, _) in enumerate(STREAMS)
            }
            for k, s in enumerate(STRATEGIES)
        }
        step = {"frames": [1, 2, 3], "error_percent": [1.0 + r, 2.0, 3.0]}
        entries.append(
            {
                "replicate": r,
                "seed": r,
                "scenes": {"a": {"scene_name": f"a_{r}", "heading_change_deg": 90.0}},
                "pretrained_weights": None,
                "errors": errors,
                "scores": scores,
                "figures": {
                    "stream": ["c", "a", "b", "a"],
                    "ground_truth_xz": [[0.0, 0.0, 1.0], [0.0, 1.0, 2.0]],
                    "trajectory_xz": {s: [[0.0, 0.1, 1.1], [0.0, 1.0, 2.1]] for s in STRATEGIES},
                    "relative_step_error_percent": {s: step for s in STRATEGIES},
                },
            }
        )
    return protocol_content(
        command="python train.py experiment=protocol_smoke",
        wall_seconds=5400.0,
        compute_seconds=9000.0,
        elapsed_seconds=9000.0,
        strategies=STRATEGIES,
        reference_strategy="dual",
        non_adapting_strategies=["fixed"],
        segment_lengths_m=[1.0, 2.0],
        table_rows=[[stream, used_for] for stream, used_for in STREAMS],
        replicates=entries,
    )


def _learner_forgetting(transfers: dict[str, tuple[list, list]], last: list[float]) -> dict:
    """One learner's entry of protocol.json's depth_forgetting: per error (bwt, fwt) values of
    two replicates; every environment's last row `last` in both."""
    return {
        error: {
            "matrices": [[[0.1, 0.2, 0.3], [0.2, 0.3, 0.4], [0.3, 0.4, 0.5], last]] * 2,
            "bwt": summary_record(bwt),
            "fwt": summary_record(fwt),
            "last_row": {e: summary_record([v, v]) for e, v in zip("cAB", last, strict=True)},
        }
        for error, (bwt, fwt) in transfers.items()
    }


def forgetting_section() -> dict:
    """protocol.json's depth_forgetting of two replicates (evaluation.protocol.forgetting)."""
    zeros = ([0.0, 0.0], [0.0, 0.0])
    return {
        "stream": ["c", "a", "b", "a"],
        "rows": ["start", "a", "b", "a"],
        "environments": ["c", "A", "B"],
        "errors": ["abs_rel", "a1"],
        "replicates": [0, 1],
        "strategies": {
            "dual": {
                "kept_learner": "generalizer",
                "learners": {
                    "generalizer": _learner_forgetting(
                        {
                            "abs_rel": ([0.02, 0.04], [-0.01, -0.01]),
                            "a1": ([-0.05, -0.03], [0.01, 0.03]),
                        },
                        [0.12, 0.15, 0.25],
                    ),
                    "expert": _learner_forgetting({"abs_rel": zeros, "a1": zeros}, [0.5, 0.5, 0.5]),
                },
            },
            "fixed": {
                "kept_learner": "network",
                "learners": {
                    "network": _learner_forgetting({"abs_rel": zeros, "a1": zeros}, [0.1, 0.2, 0.3])
                },
            },
        },
    }


def _repo(tmp_path: Path, markdown: str, result: dict | None = None) -> Path:
    root = tmp_path / "repo"
    (root / "docs" / "results" / "tiny").mkdir(parents=True)
    (root / "docs" / "results" / "tiny" / "protocol.json").write_text(
        json.dumps(result or tiny_result())
    )
    (root / "README.md").write_text(markdown)
    return root


BLOCKS = """# Results

<!-- results:tiny:aq begin -->
stale
<!-- results:tiny:aq end -->

text between

<!-- results:tiny:differences begin -->
<!-- results:tiny:differences end -->
"""


def test_render_writes_the_tables_and_their_provenance_and_check_then_passes(tmp_path, capsys):
    root = _repo(tmp_path, BLOCKS)
    assert main(["results", "render", "--check", "--root", str(root)]) == 1
    assert "results:tiny:aq: differs" in capsys.readouterr().err
    assert main(["results", "render", "--root", str(root), "--figures"]) == 0
    text = (root / "README.md").read_text()
    assert "stale" not in text and "text between" in text
    # dual AQ_trans 0.8, 0.9: mean 0.85 ± 0.071, 95 % CI 0.85 ± 12.706 * 0.05
    assert "| dual | **0.850 ± 0.071** | [0.215, 1.485] | 0.800, 0.900 |" in text
    assert "| fixed | AQ_trans | 0.350 |" in text and "2 of 2" in text
    assert "RQ_trans" not in text.split("results:tiny:differences begin")[1]  # fixed: no RQ
    assert (
        "_Generated by `cslam results render` from `docs/results/tiny/protocol.json`; data "
        "produced by `python train.py experiment=protocol_smoke` at commit `0123456789ab` "
        "in 2.50 h over all its calls (the last: 1.50 h)._"
    ) in text
    assert text.count("<!-- results:tiny:aq begin -->") == 1
    for name in ("retention_trajectory", "retention_error"):
        assert (root / "docs" / "results" / "tiny" / "figures" / f"{name}.png").stat().st_size
    assert main(["results", "render", "--check", "--root", str(root)]) == 0
    assert main(["results", "render", "--root", str(root)]) == 0
    assert (root / "README.md").read_text() == text  # rendering again changes nothing


def test_one_replicate_prints_single_values_and_says_one_run(tmp_path):
    root = _repo(tmp_path, BLOCKS.replace("tiny:differences", "tiny:errors"), tiny_result(1))
    assert main(["results", "render", "--root", str(root)]) == 0
    text = (root / "README.md").read_text()
    assert "±" not in text and "95 % CI" not in text
    assert "1 run: single values, no spread or confidence interval." in text
    assert "| AQ | c | a | **1.50** | **3.00** | _11.50_ | _23.00_ |" in text


def test_the_depth_forgetting_block_renders_where_the_protocol_scored_held_out_depth(
    tmp_path, capsys
):
    markdown = (
        "<!-- results:tiny:depth_forgetting begin -->\n<!-- results:tiny:depth_forgetting end -->\n"
    )
    root = _repo(tmp_path, markdown, {**tiny_result(), "depth_forgetting": forgetting_section()})
    assert main(["results", "render", "--root", str(root)]) == 0
    text = (root / "README.md").read_text()
    # dual's generalizer (the kept learner), BWT abs rel 0.02, 0.04: 0.03 ± 12.706 * 0.01
    assert "| dual | generalizer | **0.030 ± 0.014** | [-0.097, 0.157] | 0.020, 0.040 |" in text
    assert "| fixed | network | 0.000 ± 0.000 |" in text  # non-adapting: never ranked
    assert text.splitlines()[1].endswith("| c abs rel | A abs rel | B abs rel |")
    # the last row is ranked with fixed's too (lower is better)
    assert "| _0.120 ± 0.000_ | **0.150 ± 0.000** | **0.250 ± 0.000** |" in text
    assert "along c -> a -> b -> a" in text and "2 runs (replicates)" in text
    assert "docs/results/tiny/protocol.json" in text
    assert main(["results", "render", "--check", "--root", str(root)]) == 0
    matrix = _repo(
        tmp_path / "matrix",
        markdown.replace("depth_forgetting", "depth_matrix"),
        {**tiny_result(), "depth_forgetting": forgetting_section()},
    )
    assert main(["results", "render", "--root", str(matrix)]) == 0
    text = (matrix / "README.md").read_text()
    assert "| dual | generalizer | b | 0.300 ± 0.000 | 0.400 ± 0.000 | 0.500 ± 0.000 |" in text
    # a protocol.json from before the section (or from a run without held-out scenes): the
    # block is refused naming the file, as the other optional tables are
    old = _repo(tmp_path / "old", markdown)
    assert main(["results", "render", "--check", "--root", str(old)]) == 1
    assert (
        "results:tiny:depth_forgetting: no table 'depth_forgetting' in "
        "docs/results/tiny/protocol.json"
    ) in capsys.readouterr().err


def test_check_lists_every_block_that_differs_or_cannot_render(tmp_path, capsys):
    root = _repo(tmp_path, BLOCKS)
    assert main(["results", "render", "--root", str(root)]) == 0
    text = (root / "README.md").read_text()
    edited = text.replace("0.850 ± 0.071", "0.860 ± 0.071")
    edited += "\n<!-- results:tiny:nope begin -->\n<!-- results:tiny:nope end -->\n"
    edited += "\n<!-- results:gone:aq begin -->\n<!-- results:gone:aq end -->\n"
    (root / "README.md").write_text(edited)
    assert main(["results", "render", "--check", "--root", str(root)]) == 1
    err = capsys.readouterr().err
    assert "results:tiny:aq: differs from its protocol.json" in err
    assert "results:tiny:nope: no table 'nope'" in err
    assert "results:gone:aq: no docs/results/gone/ with protocol.json or summary.json" in err
    assert "results:tiny:differences" not in err
    assert (root / "README.md").read_text() == edited  # check writes nothing


def test_unmatched_and_duplicated_markers_are_reported_and_the_file_is_not_rewritten(
    tmp_path, capsys
):
    root = _repo(tmp_path, BLOCKS)
    assert main(["results", "render", "--root", str(root)]) == 0
    readme = root / "README.md"
    rendered = readme.read_text()
    # the end marker of the first block deleted: the block would run on into the next
    no_end = rendered.replace("<!-- results:tiny:aq end -->", "", 1)
    twice = rendered + "\n<!-- results:tiny:aq begin -->\n<!-- results:tiny:aq end -->\n"
    stray = rendered + "\n<!-- results:tiny:rq end -->\n"
    for text, reason in [
        (no_end, "results:tiny:aq: begin marker at line 3 has no end marker"),
        (twice, "results:tiny:aq: block at line"),
        (stray, "results:tiny:rq: end marker at line"),
    ]:
        readme.write_text(text)
        for mode in (["--check"], []):
            assert main(["results", "render", *mode, "--root", str(root)]) == 1
            assert reason in capsys.readouterr().err
            assert readme.read_text() == text  # neither mode rewrites a file it cannot pair


def test_the_repositorys_docs_match_their_committed_results(repo_root):
    """Every generated block of README.md and docs/*.md is what docs/results/* renders to
    (passes while there are no blocks)."""
    files = default_markdown_files(repo_root)
    assert repo_root / "README.md" in files
    problems = render_files(
        files,
        repo_root / "docs" / "results",
        check=True,
        results_dir_label="docs/results",
        conf_dir=repo_root / "conf",
    )
    assert not problems, "run `cslam results render`:\n" + "\n".join(map(str, problems))


def test_a_deliberately_edited_copy_of_the_repositorys_docs_fails_the_check(repo_root, tmp_path):
    root = tmp_path / "copy"
    (root / "docs").mkdir(parents=True)
    shutil.copy(repo_root / "README.md", root / "README.md")
    for path in (repo_root / "docs").glob("*.md"):
        shutil.copy(path, root / "docs" / path.name)
    if (repo_root / "docs" / "results").is_dir():
        shutil.copytree(repo_root / "docs" / "results", root / "docs" / "results")
    (root / "docs" / "results" / "tiny").mkdir(parents=True, exist_ok=True)
    (root / "docs" / "results" / "tiny" / "protocol.json").write_text(json.dumps(tiny_result()))
    readme = root / "README.md"
    readme.write_text(
        readme.read_text() + "\n<!-- results:tiny:rq begin -->\n<!-- results:tiny:rq end -->\n"
    )
    files = default_markdown_files(root)
    conf = repo_root / "conf"
    assert render_files(files, root / "docs" / "results", check=False, conf_dir=conf) == []
    assert render_files(files, root / "docs" / "results", check=True, conf_dir=conf) == []
    text = readme.read_text()
    block = text.split("<!-- results:tiny:rq begin -->")[1]
    readme.write_text(text.replace(block, block.replace("| dual |", "| dual (edited) |", 1)))
    problems = render_files(files, root / "docs" / "results", check=True, conf_dir=conf)
    assert [(p.name, p.table, p.path) for p in problems] == [("tiny", "rq", readme)]


@pytest.mark.parametrize("argv", [["results"], ["results", "render", "--bogus"]])
def test_the_command_line_refuses_incomplete_or_unknown_arguments(argv):
    with pytest.raises(SystemExit):
        main(argv)


@pytest.mark.parametrize(
    ("fields", "caption"),
    [
        (
            {"wall_seconds": 60.0, "compute_seconds": 7200.0},
            " in 2.00 h over all its calls (the last: 1.0 min)",
        ),
        (
            {
                "wall_seconds": 60.0,
                "compute_seconds": 7200.0,
                "config": {"protocol": {"fanout": {"merge": True}}},
            },
            " in 2.00 h of compute, its parallel jobs' times added over all its calls "
            "(the last call, the merge: 1.0 min)",
        ),
        (
            {
                "wall_seconds": 60.0,
                "compute_seconds": 7200.0,
                "elapsed_seconds": 3900.0,
                "config": {"protocol": {"fanout": {"merge": True}}},
            },
            " in 1.08 h (2.00 h of compute, its parallel jobs' times added; "
            "the last call, the merge: 1.0 min)",
        ),
        (
            {"wall_seconds": 60.0, "compute_seconds": 7100.0, "elapsed_seconds": 7200.0},
            " in 2.00 h over all its calls (the last: 1.0 min)",
        ),
        ({"wall_seconds": 60.0, "compute_seconds": 60.0, "elapsed_seconds": 60.0}, " in 1.0 min"),
        ({"wall_seconds": 60.0}, " in 1.0 min (its last call; earlier ones not recorded)"),
    ],
)
def test_the_caption_names_the_whole_runs_time_and_says_when_parallel_jobs_add_up(fields, caption):
    content = protocol_content(**fields)
    for key in ("compute_seconds", "elapsed_seconds"):  # a file from before format 3 or 4
        if key not in fields:
            del content[key]
    assert run_duration(content, "protocol.json") == caption
