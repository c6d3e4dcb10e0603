"""Checks of a composed `python train.py` config before any work starts.

`check_before_work` refuses, with a ConfigError or an input-file error naming the key or file:
a top-level key the job does not read (`+update_cycles=3` instead of `adaptation.update_cycles=3`),
a dataset chosen on the command line that the stream does not use (the default stream deploys
over its own synthetic scenes: `stream=single` deploys on `dataset`), a value that is missing
(`???`) or does not resolve, an option a component does not take or a value of the wrong type
(checked against the signature of each `_target_`), and an input file or folder that is not
there or not readable (weights, dataset roots, `init_state`). The finer checks of the
deployment (`continual_slam.deploy.validation`) follow when it is built, still before networks.
"""

from __future__ import annotations

import difflib
import inspect
import types
import typing
from collections.abc import Iterator, Mapping, Sequence
from pathlib import Path
from typing import Any

from hydra.utils import get_object
from omegaconf import DictConfig, ListConfig, OmegaConf
from omegaconf.errors import MissingMandatoryValue, OmegaConfBaseException

from continual_slam.errors import ConfigError, MissingFileError

#: what `python train.py` reads at the top level (conf/train.yaml, its groups, the experiments)
TRAIN_KEYS = frozenset(
    {
        "task",
        "seed",
        "init_state",
        "resume",
        "checks",
        "outputs",
        "viewer",
        "evaluation",
        "pretraining",
        "dataset",
        "stream",
        "model",
        "loss",
        "strategy",
        "buffer",
        "slam",
        "trainer",
        "logger",
        "adaptation",
        "protocol",  # experiment=protocol*, catalogue, update_cycles
        "data_roots",  # experiment=protocol_real
    }
)
#: what `python train.py --config-name pretrain` reads (conf/pretrain.yaml)
PRETRAIN_KEYS = frozenset(
    {
        "task",
        "seed",
        "resume",
        "data",
        "dataset",
        "model",
        "loss",
        "optimizer",
        "lr_scheduler",
        "augmentation",
        "automask_warmup_steps",
        "log_images_every_n_steps",
        "trainer",
        "logger",
        # an experiment serves both jobs (experiment=smoke): the deployment's sections it sets
        # are not read here
        "adaptation",
        "pretraining",
        "stream",
    }
)
#: keys that name a file or folder the run reads: it must exist when set
INPUT_PATH_KEYS = frozenset(
    {"root", "raw_root", "depth_root", "path", "encoder_weights_path", "loopnet_weights_path"}
)
#: Hydra's own keys of an instantiated node, not options of its target
HYDRA_NODE_KEYS = frozenset({"_target_", "_partial_", "_convert_", "_recursive_", "_args_"})


def check_before_work(
    cfg: DictConfig, overrides: Sequence[str] = (), choices: Mapping[str, str] | None = None
) -> DictConfig:
    """Refuse a config the job cannot run as the user meant (see the module docstring);
    returns it with every value resolved.

    overrides: the command line's overrides (Hydra's `overrides.task`); choices: the config
    groups' chosen options (Hydra's `runtime.choices`), to name the file a missing value is in.
    """
    known = PRETRAIN_KEYS if cfg.get("task") == "pretrain" else TRAIN_KEYS
    check_top_level_keys(cfg, known)
    if cfg.get("task") != "pretrain":
        check_dataset_is_used(cfg, overrides)
    resolved = resolve_every_value(cfg, choices or {})
    check_input_paths(resolved)
    # last: these import the components (torch and the rest, seconds), the checks above do not
    check_weights_file(resolved)
    for path, node in target_nodes(resolved):
        check_target_options(node, path)
    return resolved


def check_top_level_keys(cfg: DictConfig, known: frozenset[str]) -> None:
    """Every top-level key must be one the job reads; the message suggests where a key of that
    name is (e.g. `update_cycles` -> `adaptation.update_cycles`)."""
    unknown = sorted(set(cfg.keys()) - known)
    if not unknown:
        return
    key = unknown[0]
    nested = [f"{section}.{key}" for section in sorted(known) if _has_key(cfg, section, key)]
    close = difflib.get_close_matches(key, sorted(known), n=1)
    hint = (
        f"; did you mean {nested[0]}={_value_text(cfg[key])}?"
        if nested
        else f"; did you mean {close[0]}?"
        if close
        else ""
    )
    raise ConfigError(
        f"{key} is not a setting of this job (top-level settings: {', '.join(sorted(known))}){hint}"
    )


def check_dataset_is_used(cfg: DictConfig, overrides: Sequence[str]) -> None:
    """A `dataset=...` or `dataset.x=...` override does nothing unless the stream refers to
    `${dataset}` (stream=single does; the default stream=paper deploys over its own scenes)."""
    given = [o for o in overrides if _override_key(o).split(".")[0] == "dataset"]
    if not given or _refers_to(cfg.get("stream"), "${dataset"):
        return
    raise ConfigError(
        f"{given[0]} is not used: this stream deploys over its own scenes and never reads "
        "`dataset`; add stream=single to deploy on the dataset (stream=single has no "
        "pre-training stage: give model.weights or init_state)"
    )


def resolve_every_value(cfg: DictConfig, choices: Mapping[str, str]) -> DictConfig:
    """`cfg` with every interpolation resolved; a missing value (`???`) or one that does not
    resolve is a ConfigError naming its key."""
    try:
        container = OmegaConf.to_container(cfg, resolve=True, throw_on_missing=True)
    except MissingMandatoryValue as error:
        key = str(error.full_key)
        group = key.split(".")[0]
        source = f" (conf/{group}/{choices[group]}.yaml describes it)" if group in choices else ""
        raise ConfigError(
            f"{key} must be given: add {key}=<value> to the command{source}"
        ) from None
    except OmegaConfBaseException as error:
        key = getattr(error, "full_key", None)
        raise ConfigError(f"{key}: {error.msg}" if key else str(error)) from None
    return OmegaConf.create(container)


def target_nodes(node: Any, path: str = "") -> Iterator[tuple[str, DictConfig]]:
    """(dotted path, node) of every mapping with a `_target_` below `node`, outermost first."""
    if isinstance(node, DictConfig):
        if "_target_" in node:
            yield path, node
        for key, child in node.items():
            yield from target_nodes(child, f"{path}.{key}" if path else str(key))
    elif isinstance(node, ListConfig):
        for index, child in enumerate(node):
            yield from target_nodes(child, f"{path}[{index}]")


def check_target_options(node: DictConfig, path: str) -> None:
    """Each option of an instantiated node must be a parameter of its target, with a value of
    the parameter's annotated type where that is a plain type (int, float, bool, str, a
    Literal, or an optional or union of them)."""
    target = str(node._target_)
    try:
        callable_ = get_object(target)
    except Exception as error:
        raise ConfigError(f"{path}._target_ {target!r} cannot be imported ({error})") from None
    declaring = _declaring_callable(callable_)
    try:
        parameters = dict(inspect.signature(declaring).parameters)
    except (TypeError, ValueError):  # a builtin without a signature: nothing to check against
        return
    if declaring is not callable_:  # an __init__: its first parameter is the instance
        parameters.pop(next(iter(parameters)))
    takes_any = any(p.kind is inspect.Parameter.VAR_KEYWORD for p in parameters.values())
    hints = _type_hints(declaring)
    for key, value in node.items():
        key = str(key)
        if key in HYDRA_NODE_KEYS:
            continue
        if key not in parameters:
            if takes_any:
                continue
            options = [n for n, p in parameters.items() if p.kind is not p.VAR_POSITIONAL]
            close = difflib.get_close_matches(key, options, n=1)
            hint = f"; did you mean {path}.{close[0]}?" if close else ""
            raise ConfigError(
                f"{path}.{key} is not an option of {target} (its options: {', '.join(options)})"
                f"{hint}"
            )
        if key in hints and not _matches(value, hints[key]):
            raise ConfigError(f"{path}.{key} must be {_describe(hints[key])}, got {value!r}")


def check_input_paths(cfg: DictConfig) -> None:
    """Every set INPUT_PATH_KEYS value and `init_state` must exist."""
    for key_path, value in _leaves(cfg):
        name = key_path.rsplit(".", 1)[-1]
        if name in INPUT_PATH_KEYS and isinstance(value, str) and value:
            if not Path(value).expanduser().exists():
                raise MissingFileError(f"{key_path}: {value} does not exist")
    init_state = cfg.get("init_state")
    if init_state and not Path(str(init_state)).expanduser().is_dir():
        raise MissingFileError(f"init_state: {init_state} is not a folder (a run's state/)")


def check_weights_file(cfg: DictConfig) -> None:
    """`model.weights.path` in this project's format must be a readable weights file (the
    other formats are folders, checked file by file when they load)."""
    weights = OmegaConf.select(cfg, "model.weights")
    if weights is None or not weights.get("path") or weights.get("format", "native") != "native":
        return
    from continual_slam.networks.checkpoints import read_weights_file  # imports torch

    read_weights_file(Path(str(weights.path)).expanduser())


def _leaves(node: Any, path: str = "") -> Iterator[tuple[str, Any]]:
    if isinstance(node, DictConfig):
        for key, child in node.items():
            yield from _leaves(child, f"{path}.{key}" if path else str(key))
    elif isinstance(node, ListConfig):
        for index, child in enumerate(node):
            yield from _leaves(child, f"{path}[{index}]")
    else:
        yield path, node


def _declaring_callable(callable_: Any) -> Any:
    """The function whose parameters are `callable_`'s options: a function itself; for a class
    the first `__init__` along its bases that names its parameters (a subclass's
    `__init__(self, *args, **kwargs)` passes them on to its base)."""
    if not inspect.isclass(callable_):
        return callable_
    for cls in callable_.__mro__[:-1]:  # object's __init__ says nothing
        init = cls.__dict__.get("__init__")
        if init is None or not inspect.isfunction(init):
            continue
        named = [
            p
            for p in list(inspect.signature(init).parameters.values())[1:]
            if p.kind not in (p.VAR_POSITIONAL, p.VAR_KEYWORD)
        ]
        if named:
            return init
    return callable_.__init__


def _type_hints(function: Any) -> dict[str, Any]:
    try:
        return typing.get_type_hints(function)
    except Exception:  # an annotation that does not evaluate here: its values are not checked
        return {}


def _matches(value: Any, annotation: Any) -> bool:
    """Whether a config value fits `annotation`; True for annotations this check does not
    judge (containers, classes, paths)."""
    origin = typing.get_origin(annotation)
    if origin in (typing.Union, types.UnionType):
        members = typing.get_args(annotation)
        if not all(_judged(m) for m in members):
            return True
        return any(_matches(value, m) for m in members)
    if origin is typing.Literal:
        return value in typing.get_args(annotation)
    if annotation is type(None):
        return value is None
    if annotation is bool:
        return isinstance(value, bool)
    if annotation is int:
        return isinstance(value, int) and not isinstance(value, bool)
    if annotation is float:
        return isinstance(value, int | float) and not isinstance(value, bool)
    if annotation is str:
        return isinstance(value, str)
    return True


def _judged(annotation: Any) -> bool:
    return annotation in (bool, int, float, str, type(None)) or (
        typing.get_origin(annotation) is typing.Literal
    )


def _describe(annotation: Any) -> str:
    names = {bool: "true or false", int: "an integer", float: "a number", str: "a string"}
    origin = typing.get_origin(annotation)
    if origin in (typing.Union, types.UnionType):
        return " or ".join(_describe(m) for m in typing.get_args(annotation))
    if origin is typing.Literal:
        return "one of " + ", ".join(repr(v) for v in typing.get_args(annotation))
    if annotation is type(None):
        return "null"
    return names.get(annotation, str(annotation))


def _override_key(override: str) -> str:
    """`+a.b=1` -> `a.b`; `dataset=kitti` -> `dataset`; `+addon@x.y=z` -> `addon`."""
    key = override.lstrip("+~").split("=", 1)[0]
    return key.split("@", 1)[0]


def _refers_to(node: Any, text: str) -> bool:
    """Whether any string of `node`, interpolations unresolved, contains `text`."""
    if node is None:
        return False
    container = OmegaConf.to_container(node, resolve=False) if OmegaConf.is_config(node) else node
    stack = [container]
    while stack:
        item = stack.pop()
        if isinstance(item, str) and text in item:
            return True
        if isinstance(item, Mapping):
            stack.extend(item.values())
        elif isinstance(item, list):
            stack.extend(item)
    return False


def _has_key(cfg: DictConfig, section: str, key: str) -> bool:
    node = cfg.get(section)
    return isinstance(node, DictConfig) and key in node


def _value_text(value: Any) -> str:
    return str(OmegaConf.to_container(value) if OmegaConf.is_config(value) else value)
