"""Results tables in Markdown files, generated from committed result files.

A Markdown file holds generated blocks between markers:

    <!-- results:<name>:<table> begin -->
    ...
    <!-- results:<name>:<table> end -->

<name> is a folder `<results_dir>/<name>/` (docs/results/ in the repository) with a
protocol.json (`python train.py experiment=protocol`; <table> one of report.build_tables' names:
errors, aq, rq, and where the run made them differences, update_cycles, depth_forgetting), a
summary.json (any `python train.py` deployment;
<table> `scenes`, evaluation.run_summary) or a table.json (one table an analysis script wrote:
title, columns, rows, formats by column index, notes; <table> `table`); the name `config` (table
`groups`) is the repository's conf/ groups (`ConfigGroupsTable`). Rendering replaces each
block's content with the table made from that file and a line naming the command and the commit
that produced the data; checking reports every block whose content differs (or whose result or
table does not exist) without writing. Markers that pair with none (a begin without its end, an
end without its begin) and a block given twice in one file are reported, and such a file is not
rewritten.

`cslam results add RUN NAME` (publish_result) copies a run's result files into
`<results_dir>/NAME/`, NAME a plain folder name: it fills a hidden staging folder beside it,
draws the figures there, and only then puts it in the place of the old folder, so a run it
refuses (a scene folder missing, a summary that disagrees with the run's progress) or a failure
half-way leaves the results as they were.
"""

from __future__ import annotations

import json
import os
import re
import shutil
import tempfile
from collections.abc import Iterable, Mapping
from dataclasses import dataclass
from pathlib import Path

import cv2

from continual_slam.config_groups import config_groups
from continual_slam.evaluation.overlay import VIDEO_FILE, last_video_frame
from continual_slam.evaluation.protocol.figures import draw_figures
from continual_slam.evaluation.protocol.report import build_tables
from continual_slam.evaluation.protocol.result import ProtocolResult
from continual_slam.evaluation.run_summary import plot_run_summary, run_summary_table
from continual_slam.evaluation.tables import Table

COMMAND = "cslam results render"
RESULT_FILES = ("protocol.json", "summary.json", "table.json")
DIFFERS = "differs from its "
BLOCK = re.compile(
    r"(?P<begin><!-- results:(?P<name>[\w.-]+):(?P<table>[\w-]+) begin -->\n)"
    r"(?P<content>.*?)"
    r"(?P<end><!-- results:(?P=name):(?P=table) end -->)",
    re.DOTALL,
)
MARKER = re.compile(r"<!-- results:(?P<name>[\w.-]+):(?P<table>[\w-]+) (?P<kind>begin|end) -->")
#: a results folder's name: a plain name that block markers can spell, no path, not hidden
RESULT_NAME = re.compile(r"[\w-][\w.-]*")
#: a path outside the repository in a recorded command or note: absolute, or up from it
OUTSIDE_PATH = re.compile(r"(?<![\w./:-])(?:/|\.\./)[^\s'\"`,;)]*")


def outside_paths_shortened(text: str) -> str:
    """`text` with each path outside the repository shown as `.../<its last part>`: the folder
    a run was written to or read from on the machine that made it means nothing to a reader
    (`/data/runs/rep_0` -> `.../rep_0`, `../kitti_odometry` -> `.../kitti_odometry`)."""

    def shortened(match: re.Match) -> str:
        last = match[0].rstrip("/").rsplit("/", 1)[-1]
        return f".../{last}" if last not in ("", "..") else match[0]

    return OUTSIDE_PATH.sub(shortened, text)


@dataclass(frozen=True)
class BlockProblem:
    """A block of `path` that is not what its result renders to, and why."""

    path: Path
    name: str
    table: str
    reason: str

    def __str__(self) -> str:
        return f"{self.path}: results:{self.name}:{self.table}: {self.reason}"


@dataclass(frozen=True)
class CommittedResult:
    """A results folder's file (protocol.json, summary.json or table.json) and its content; a
    protocol.json also as its ProtocolResult (`protocol`)."""

    file: str
    content: Mapping
    protocol: ProtocolResult | None = None

    def provenance(self, name: str, results_dir_label: str) -> str:
        return provenance_line(name, self, results_dir_label)

    def tables(self) -> dict[str, Table]:
        if self.protocol is not None:
            return build_tables(self.protocol)
        if self.file == "summary.json":
            return {"scenes": run_summary_table(self.content["scenes"])}
        content = self.content
        return {
            "table": Table(
                title=str(content["title"]),
                columns=list(content["columns"]),
                rows=[list(row) for row in content["rows"]],
                formats={int(k): str(v) for k, v in content.get("formats", {}).items()},
                notes=[outside_paths_shortened(str(n)) for n in content.get("notes", [])],
            )
        }


@dataclass(frozen=True)
class ConfigGroupsTable:
    """The block results:config:groups: the config groups of a conf/ folder, one row each
    (continual_slam.config_groups), so the docs' table follows the files."""

    conf_dir: Path
    file: str = "conf/"

    def provenance(self, name: str, results_dir_label: str) -> str:
        return f"_Generated by `{COMMAND}` from the YAML files in `conf/`._"

    def tables(self) -> dict[str, Table]:
        rows = [
            [
                f"`{group.name}`",
                group.description,
                ", ".join(
                    f"`{option}`" + (" (default)" if option == group.default else "")
                    for option in group.options
                ),
            ]
            for group in config_groups(self.conf_dir)
        ]
        notes = [
            "An installed plugin can add options to a group (plugins/continual_slam_lwf adds "
            "the strategy `lwf`); `python train.py --help` lists the groups as installed."
        ]
        return {
            "groups": Table(
                "Config groups", ["group", "what it chooses", "options"], rows, {}, notes=notes
            )
        }


#: the name of the generated config-groups block's "result"
CONFIG_GROUPS = "config"


def load_result(folder: Path) -> CommittedResult | None:
    """The result of one results folder: its first file of RESULT_FILES, or None."""
    for file in RESULT_FILES:
        path = folder / file
        if path.is_file():
            content = json.loads(path.read_text())
            if file == "protocol.json":
                return CommittedResult(file, content, ProtocolResult.from_dict(content, str(path)))
            return CommittedResult(file, content)
    return None


def load_results(results_dir: Path) -> dict[str, CommittedResult]:
    """{name: its result} of every results_dir/<name>/ holding one of RESULT_FILES."""
    if not results_dir.is_dir():
        return {}
    folders = sorted(
        path for path in results_dir.iterdir() if path.is_dir() and RESULT_NAME.fullmatch(path.name)
    )
    loaded = {folder.name: load_result(folder) for folder in folders}
    return {name: result for name, result in loaded.items() if result is not None}


def _hours_or_minutes(seconds: float) -> str:
    return f"{seconds / 3600:.2f} h" if seconds >= 3600 else f"{seconds / 60:.1f} min"


def _fanned_out(content: Mapping) -> bool:
    """True for a protocol.json that a fan-out's merge job wrote (its units ran side by side)."""
    protocol = (content.get("config") or {}).get("protocol") or {}
    return bool((protocol.get("fanout") or {}).get("merge"))


def run_duration(content: Mapping, file: str) -> str:
    """' in <time>' for a caption: a run's whole time over every call where the file records it
    (`elapsed_seconds`, the time any of its work ran, or else `compute_seconds`, with the last
    call's beside it when they differ; a fan-out's parallel jobs' times add up in the compute,
    and the caption says so); a run file from before either says its time is the last call's; a
    script's table.json is one call."""
    wall = content.get("wall_seconds")
    compute, elapsed = content.get("compute_seconds"), content.get("elapsed_seconds")
    if wall and compute and _fanned_out(content):
        merge = f"the last call, the merge: {_hours_or_minutes(wall)}"
        if elapsed:
            return (
                f" in {_hours_or_minutes(elapsed)} ({_hours_or_minutes(compute)} of compute, "
                f"its parallel jobs' times added; {merge})"
            )
        return (
            f" in {_hours_or_minutes(compute)} of compute, its parallel jobs' times added over "
            f"all its calls ({merge})"
        )
    total = elapsed or compute
    if total and wall and abs(total - wall) > 0.01 * total:
        return (
            f" in {_hours_or_minutes(total)} over all its calls (the last: "
            f"{_hours_or_minutes(wall)})"
        )
    if total or wall:
        last_call_only = file != "table.json" and not total
        return f" in {_hours_or_minutes(total or wall)}" + (
            " (its last call; earlier ones not recorded)" if last_call_only else ""
        )
    return ""


def provenance_line(name: str, result: CommittedResult, results_dir_label: str) -> str:
    content = result.content
    git = content.get("git") or {}
    commit = str(git.get("commit", "unknown"))
    dirty = " plus uncommitted changes" if git.get("dirty") else ""
    command = content.get("command")
    made_by = f" by `{outside_paths_shortened(str(command))}`" if command else ""
    duration = run_duration(content, result.file)
    return (
        f"_Generated by `{COMMAND}` from `{results_dir_label}/{name}/{result.file}`; "
        f"data produced{made_by} at commit `{commit[:12]}`{dirty}{duration}._"
    )


def render_block(
    name: str, table: str, result: CommittedResult | ConfigGroupsTable, results_dir_label: str
) -> str:
    """The content of block results:<name>:<table> (KeyError for a table the result does not
    give: an unknown name, or an optional table its run did not make)."""
    tables = result.tables()
    if table not in tables:
        raise KeyError(
            f"no table {table!r} in {results_dir_label}/{name}/{result.file} (has {sorted(tables)})"
        )
    markdown = tables[table].to_markdown(heading=False)
    return f"{markdown}\n{result.provenance(name, results_dir_label)}\n"


def render_text(
    text: str, path: Path, results: Mapping[str, CommittedResult], results_dir_label: str
) -> tuple[str, list[BlockProblem]]:
    """`text` with every block rendered, and the blocks that differed or could not render
    (those keep their content)."""
    problems: list[BlockProblem] = []
    cache: dict[tuple[str, str], str] = {}

    def replace(match: re.Match) -> str:
        name, table = match["name"], match["table"]
        if name not in results:
            problems.append(
                BlockProblem(
                    path,
                    name,
                    table,
                    f"no {results_dir_label}/{name}/ with {' or '.join(RESULT_FILES)}",
                )
            )
            return match[0]
        try:
            content = cache.setdefault(
                (name, table), render_block(name, table, results[name], results_dir_label)
            )
        except KeyError as error:
            problems.append(BlockProblem(path, name, table, str(error.args[0])))
            return match[0]
        if content != match["content"]:
            problems.append(BlockProblem(path, name, table, DIFFERS + results[name].file))
        return match["begin"] + content + match["end"]

    return BLOCK.sub(replace, text), problems


def marker_problems(text: str, path: Path) -> list[BlockProblem]:
    """Markers of `text` that pair with none, and blocks given twice in it."""
    problems: list[BlockProblem] = []
    seen: set[tuple[str, str]] = set()
    opened: re.Match | None = None

    def line(match: re.Match) -> int:
        return text.count("\n", 0, match.start()) + 1

    def problem(match: re.Match, reason: str) -> None:
        problems.append(BlockProblem(path, match["name"], match["table"], reason))

    for match in MARKER.finditer(text):
        key = (match["name"], match["table"])
        if match["kind"] == "begin":
            if opened is not None:
                problem(opened, f"begin marker at line {line(opened)} has no end marker")
            opened = match
            continue
        if opened is None or (opened["name"], opened["table"]) != key:
            if opened is not None:
                problem(opened, f"begin marker at line {line(opened)} has no end marker")
            problem(match, f"end marker at line {line(match)} has no begin marker")
            opened = None
            continue
        if key in seen:
            problem(opened, f"block at line {line(opened)} is given twice in this file")
        seen.add(key)
        opened = None
    if opened is not None:
        problem(opened, f"begin marker at line {line(opened)} has no end marker")
    return problems


def default_markdown_files(root: Path) -> list[Path]:
    """README.md and docs/*.md under `root` (those that exist)."""
    files = [root / "README.md", *sorted((root / "docs").glob("*.md"))]
    return [path for path in files if path.is_file()]


def render_files(
    paths: Iterable[Path],
    results_dir: Path,
    check: bool,
    results_dir_label: str | None = None,
    conf_dir: Path | None = None,
) -> list[BlockProblem]:
    """Render (or with `check`, only compare) the blocks of every file; returns the problems:
    in check mode every block that differs, otherwise blocks that could not be rendered.
    `conf_dir`: the conf/ folder whose groups the block results:config:groups shows."""
    results: dict = load_results(results_dir)
    if conf_dir is not None:
        results[CONFIG_GROUPS] = ConfigGroupsTable(conf_dir)
    label = results_dir_label or results_dir.as_posix()
    problems: list[BlockProblem] = []
    for path in paths:
        text = path.read_text()
        broken = marker_problems(text, path)
        if broken:  # not rewritten: a block's extent is not known
            problems += broken
            continue
        rendered, found = render_text(text, path, results, label)
        if check:
            problems += found
            continue
        problems += [p for p in found if not p.reason.startswith(DIFFERS)]
        if rendered != text:
            path.write_text(rendered)
    return problems


def render_repository(
    root: Path,
    results_dir: Path | None = None,
    files: list[Path] | None = None,
    check: bool = False,
    figures: bool = False,
) -> tuple[list[Path], list[BlockProblem], list[Path]]:
    """`cslam results render`: the blocks of `files` (default: README.md and docs/*.md) from
    `results_dir` (default: <root>/docs/results), with provenance lines naming it relative to
    `root`; `figures` also re-draws every result's figures (not with `check`). Returns the
    files, the problems (see render_files) and the figures drawn."""
    results_dir = results_dir or root / "docs" / "results"
    try:
        label = results_dir.resolve().relative_to(root.resolve()).as_posix()
    except ValueError:
        label = results_dir.as_posix()
    files = files or default_markdown_files(root)
    problems = render_files(
        files, results_dir, check=check, results_dir_label=label, conf_dir=root / "conf"
    )
    drawn: list[Path] = []
    if figures and not check:
        for folder in sorted(
            path
            for path in results_dir.iterdir()
            if path.is_dir() and RESULT_NAME.fullmatch(path.name)
        ):
            drawn += draw_result_figures(folder)
    return files, problems, drawn


RUN_SCENE_FILES = (
    "trajectory.txt",
    "ground_truth.txt",
    "trajectory_odometry.txt",  # slam=gtsam: summary.png draws the odometry beside the result
    "map.png",  # slam=gtsam: the map against the world's geometry, shown in the docs
    "diagnostics.png",  # per frame: losses, step against the truth, depth: where a run breaks
)
OVERLAY_STILL = "overlay_last_frame.png"  # from a scene's overlay.mp4 (outputs.video=true)


def add_result(run_dir: Path, target: Path) -> list[Path]:
    """Copy a run folder's result files into `target` (a results folder); returns the copies.

    A protocol run gives protocol.json (read first: one of another schema version is refused);
    a `python train.py` run summary.json and, for each scene it lists, the scene files of
    RUN_SCENE_FILES (those that exist) and, from a scene's overlay.mp4, its last frame as
    overlay_last_frame.png."""
    if (run_dir / "protocol.json").is_file():
        ProtocolResult.read(run_dir / "protocol.json")
        target.mkdir(parents=True, exist_ok=True)
        shutil.copyfile(run_dir / "protocol.json", target / "protocol.json")
        return [target / "protocol.json"]
    summary_path = run_dir / "summary.json"
    if not summary_path.is_file():
        raise FileNotFoundError(f"{run_dir}: neither protocol.json nor summary.json")
    scenes = json.loads(summary_path.read_text()).get("scenes")
    if not isinstance(scenes, list):
        raise ValueError(f"{summary_path}: no list of scenes")
    target.mkdir(parents=True, exist_ok=True)
    copied = [target / "summary.json"]
    shutil.copyfile(summary_path, copied[0])
    for row in scenes:
        for file in RUN_SCENE_FILES:
            source = run_dir / "scenes" / row["scene"] / file
            if source.is_file():
                destination = target / "scenes" / row["scene"] / file
                destination.parent.mkdir(parents=True, exist_ok=True)
                shutil.copyfile(source, destination)
                copied.append(destination)
        video = run_dir / "scenes" / row["scene"] / VIDEO_FILE
        if video.is_file():
            still = target / "scenes" / row["scene"] / OVERLAY_STILL
            still.parent.mkdir(parents=True, exist_ok=True)
            cv2.imwrite(str(still), last_video_frame(video))
            copied.append(still)
    return copied


def check_result_name(name: str) -> str:
    """`name` when it is a plain results folder name (RESULT_NAME), else ValueError."""
    if not RESULT_NAME.fullmatch(name):
        raise ValueError(
            f"results name {name!r}: a plain folder name of letters, digits and _ . - (not "
            "starting with a dot), which <results_dir>/NAME/ and results:NAME:<table> both spell"
        )
    return name


def check_run_complete(run_dir: Path, finished_scenes: list[str] | None = None) -> None:
    """ValueError unless a `python train.py` run folder holds what its summary.json lists:
    every scene's folder and, where given, the run's saved progress' finished scenes."""
    summary_path = run_dir / "summary.json"
    if not summary_path.is_file():
        return
    scenes = json.loads(summary_path.read_text()).get("scenes")
    if not isinstance(scenes, list):
        raise ValueError(f"{summary_path}: no list of scenes")
    names = [str(row["scene"]) for row in scenes]
    for name in names:
        if not (run_dir / "scenes" / name).is_dir():
            raise ValueError(
                f"{summary_path} lists scene {name}, but {run_dir / 'scenes' / name} is missing"
            )
    if finished_scenes is not None and list(finished_scenes) != names:
        raise ValueError(
            f"{summary_path} lists {len(names)} scene(s), the run's saved progress "
            f"{len(finished_scenes)} finished ({', '.join(finished_scenes) or 'none'}): the "
            "summary does not match the run (resume the run to finish it)"
        )


def publish_result(
    run_dir: Path, results_dir: Path, name: str, finished_scenes: list[str] | None = None
) -> tuple[Path, list[Path], list[Path]]:
    """`cslam results add`: the run's result files (add_result) and figures
    (draw_result_figures) in `<results_dir>/<name>/`, replacing what was there only once all of
    them are written. Returns the folder, the copied files and the figures (their final paths).
    finished_scenes: the run's saved progress (state/progress.json), where it has one. Raises
    ValueError for a name that is not a plain one or a run that is incomplete (check_run_complete;
    nothing is written then) and FileNotFoundError for a folder without results."""
    check_result_name(name)
    check_run_complete(run_dir, finished_scenes)
    target = results_dir / name
    results_dir.mkdir(parents=True, exist_ok=True)
    staging = Path(tempfile.mkdtemp(prefix=f".{name}.adding-", dir=results_dir))
    try:
        copied = add_result(run_dir, staging)
        drawn = draw_result_figures(staging)
        replaced = target.with_name(f".{name}.replaced-{os.getpid()}")
        if target.exists():
            target.rename(replaced)
        staging.rename(target)
    except BaseException:
        shutil.rmtree(staging, ignore_errors=True)
        raise
    shutil.rmtree(replaced, ignore_errors=True)

    def final(paths: list[Path]) -> list[Path]:
        return [target / path.relative_to(staging) for path in paths]

    return target, final(copied), final(drawn)


def draw_result_figures(folder: Path) -> list[Path]:
    """Re-draw a results folder's figures from its committed files: figures/*.png from a
    protocol.json, summary.png from a summary.json and its scenes' trajectories."""
    result = load_result(folder)
    if result is None:
        return []
    if result.protocol is not None:
        return list(draw_figures(result.protocol, folder / "figures"))
    if result.file == "table.json":
        return []
    plot_run_summary(folder / "summary.png", folder / "scenes", list(result.content["scenes"]))
    return [folder / "summary.png"]
