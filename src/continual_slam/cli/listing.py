"""What `cslam list` prints: one line per name with its one-line description.

Registered components are described by the first sentence of their class docstring. Strategies
are listed from Hydra's `strategy` group instead (conf/strategy/ plus the folders plugins add
through a SearchPathPlugin), so the presets and aliases there are listed beside the registered
strategies: a preset by its YAML's header comment and what it composes, e.g.
`ewc  expert + ewc add-on on network (ewc_lambda 100, fisher_decay 1): ...`, an alias as
`replay  = general: ...`. Registered strategies without a YAML stay listed.
"""

from __future__ import annotations

import contextlib
import inspect
import re
from collections.abc import Iterator
from importlib import resources
from pathlib import Path
from typing import Any

import yaml
from hydra import compose, initialize_config_dir
from hydra.core.global_hydra import GlobalHydra
from hydra.utils import get_class
from omegaconf import OmegaConf

from continual_slam.registry import REGISTRIES, STRATEGIES

#: this checkout's conf/ (found as `ContinualSLAM.from_config` finds it)
CONF_DIR = Path(__file__).resolve().parents[3] / "conf"
STRATEGY_GROUP = "strategy"

# a full stop, "!" or "?" that ends a sentence: followed by whitespace or the end, not the stop
# of "e.g.", "i.e.", "cf." or "et al."
_SENTENCE_END = re.compile(r"(?<!\be\.g)(?<!\bi\.e)(?<!\bcf)(?<!\bal)[.!?](?=\s|$)")


def first_sentence(text: str) -> str:
    """The first sentence of a docstring or comment, on one line: the first paragraph's lines
    joined up to the first full stop that ends a sentence (the whole paragraph if none does)."""
    paragraph = []
    for line in inspect.cleandoc(text or "").splitlines():
        if not line.strip():
            if paragraph:
                break
            continue
        paragraph.append(line.strip())
    joined = " ".join(paragraph)
    end = _SENTENCE_END.search(joined)
    return joined[: end.end()] if end else joined


def docstring_summary(obj: Any) -> str:
    """The first sentence of `obj`'s docstring, on one line."""
    return first_sentence(obj.__doc__ or "")


def header_comment(text: str) -> str:
    """The comment lines a YAML file starts with, without their `#` (Hydra's `# @package`
    directives left out); an empty comment line stays as a paragraph break."""
    lines = []
    for line in text.splitlines():
        stripped = line.strip()
        if not stripped.startswith("#"):
            break
        comment = stripped[1:]
        comment = comment[1:] if comment.startswith(" ") else comment
        if not comment.startswith("@"):
            lines.append(comment)
    return "\n".join(lines)


def registry_entries(kind: str) -> list[tuple[str, str]]:
    """(name, first docstring sentence) of every name registered under `kind`."""
    return [(name, docstring_summary(cls)) for name, cls in REGISTRIES[kind].items()]


@contextlib.contextmanager
def _hydra(config_dir: Path) -> Iterator[None]:
    if GlobalHydra.instance().is_initialized():  # inside a Hydra app: its search path
        yield
        return
    with initialize_config_dir(config_dir=str(config_dir.resolve()), version_base="1.3"):
        yield


def _config_text(group: str, name: str) -> str | None:
    """The text of `<group>/<name>.yaml` from the first folder of Hydra's search path that has
    it (the one Hydra composes), or None."""
    relative = f"{group}/{name}.yaml"
    for element in GlobalHydra.instance().config_loader().get_search_path().get_path():
        scheme, _, location = (element.path or "").rpartition("://")
        if scheme in ("", "file"):  # Hydra's file paths may go without their scheme
            path = Path(location) / relative
            if path.is_file():
                return path.read_text(encoding="utf-8")
        elif scheme == "pkg":
            try:
                resource = resources.files(location.replace("/", ".").rstrip("."))
            except (ModuleNotFoundError, TypeError, ValueError):
                continue
            resource = resource.joinpath(*relative.split("/"))
            if resource.is_file():
                return resource.read_text(encoding="utf-8")
    return None


def _base_option(raw: Any, group: str) -> str | None:
    """The option of the same group a config's defaults list composes, if any."""
    defaults = raw.get("defaults") if isinstance(raw, dict) else None
    for entry in defaults or []:
        if not isinstance(entry, str) or entry == "_self_" or "@" in entry:
            continue
        if entry.startswith("/"):
            if not entry.startswith(f"/{group}/"):
                continue
            entry = entry[len(group) + 2 :]
        return entry
    return None


def _composed(name: str) -> dict:
    node = compose(config_name=None, overrides=[f"+{STRATEGY_GROUP}={name}"])[STRATEGY_GROUP]
    return OmegaConf.to_container(node, resolve=False)


def _value(value: Any) -> str:
    return f"{value:g}" if isinstance(value, float) else str(value)


def _is_shown(key: str, value: Any) -> bool:
    """An option worth a listing: a set scalar, not an interpolation or a Hydra keyword."""
    return (
        not key.startswith("_")
        and isinstance(value, (bool, int, float, str))
        and not (isinstance(value, str) and "${" in value)
    )


def _options(node: dict) -> str:
    shown = [f"{k} {_value(v)}" for k, v in node.items() if _is_shown(k, v)]
    return f" ({', '.join(shown)})" if shown else ""


def composition(base: str, base_node: dict, node: dict) -> str:
    """What a preset adds to the strategy it composes: `= base` when nothing,
    `base + ewc add-on on network (ewc_lambda 100, ...)` for add-ons, `, key value` for options
    it sets itself."""
    parts = [base]
    base_addons = base_node.get("addons") or {}
    for learner, addons in (node.get("addons") or {}).items():
        for key, addon in (addons or {}).items():
            if (base_addons.get(learner) or {}).get(key) != addon:
                parts.append(f"{key} add-on on {learner}{_options(addon or {})}")
    text = " + ".join(parts)
    changed = [
        f"{key} {_value(value)}" if _is_shown(key, value) else key
        for key, value in node.items()
        if key not in ("addons", "_partial_") and base_node.get(key) != value
    ]
    if changed:
        text += ", " + ", ".join(changed)
    return f"= {base}" if text == base else text


def _strategy_description(name: str, raw: Any, text: str) -> str:
    target = raw.get("_target_") if isinstance(raw, dict) else None
    if target:
        with contextlib.suppress(ImportError, ValueError, AttributeError):  # then by name
            return docstring_summary(get_class(target))
    if name in STRATEGIES:
        return docstring_summary(STRATEGIES.get(name))
    return first_sentence(header_comment(text))


def strategy_entries(config_dir: Path = CONF_DIR) -> list[tuple[str, str]]:
    """(name, one-line description) of every option of Hydra's strategy group and every
    registered strategy: a registered strategy's first docstring sentence; for a preset or an
    alias (a YAML composing another strategy of the group) what it composes and the first
    sentence of its header comment. Registered names only, when `config_dir` has no
    strategy group (an installed package without its conf/)."""
    if not (config_dir / STRATEGY_GROUP).is_dir() and not GlobalHydra.instance().is_initialized():
        return registry_entries("strategies")
    entries: dict[str, str] = {}
    with _hydra(config_dir):
        loader = GlobalHydra.instance().config_loader()
        for name in loader.get_group_options(STRATEGY_GROUP):
            text = _config_text(STRATEGY_GROUP, name) or ""
            raw = yaml.safe_load(text) if text else None
            base = _base_option(raw, STRATEGY_GROUP)
            if base is None:
                entries[name] = _strategy_description(name, raw, text)
                continue
            composes = composition(base, _composed(base), _composed(name))
            description = first_sentence(header_comment(text))
            entries[name] = f"{composes}: {description}" if description else composes
    for name, cls in STRATEGIES.items():
        entries.setdefault(name, f"{docstring_summary(cls)} (registered; no {STRATEGY_GROUP} YAML)")
    return sorted(entries.items())


def entries(kind: str) -> list[tuple[str, str]]:
    """What `cslam list <kind>` prints for a registry kind."""
    return strategy_entries() if kind == "strategies" else registry_entries(kind)
