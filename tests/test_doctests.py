"""Docstring examples run as doctests: every module of `continual_slam` whose source holds `>>>`."""

from __future__ import annotations

import doctest
import importlib
import importlib.util
import io
import pkgutil
from pathlib import Path

import pytest

import continual_slam

# lit/options.py; geometry/transforms.py and projection.py; evaluation/kitti_metric.py,
# alignment.py, continual_metrics.py and heading.py. Fewer means examples were lost (or the walk
# found nothing), so the examples' test cannot pass by running none.
MIN_MODULES_WITH_EXAMPLES = 7


def _raise(name: str) -> None:
    raise ImportError(f"cannot import package {name} while walking continual_slam")


def modules_with_examples() -> list[str]:
    """The names of the package's modules whose source contains `>>>`."""
    names = []
    packages = pkgutil.walk_packages(continual_slam.__path__, "continual_slam.", onerror=_raise)
    for info in packages:
        spec = importlib.util.find_spec(info.name)
        if spec is None or not (spec.origin or "").endswith(".py"):
            continue
        if ">>>" in Path(spec.origin).read_text(encoding="utf-8"):
            names.append(info.name)
    return sorted(names)


MODULES = modules_with_examples()


def test_enough_modules_carry_examples():
    assert len(MODULES) >= MIN_MODULES_WITH_EXAMPLES, f"modules with examples: {MODULES}"


@pytest.mark.parametrize("name", MODULES)
def test_docstring_examples(name):
    module = importlib.import_module(name)
    tests = [test for test in doctest.DocTestFinder().find(module) if test.examples]
    assert tests, f"{name}: `>>>` in the source but in no docstring that doctest finds"
    runner = doctest.DocTestRunner(optionflags=doctest.ELLIPSIS | doctest.NORMALIZE_WHITESPACE)
    report = io.StringIO()
    for test in tests:
        runner.run(test, out=report.write)
    assert runner.failures == 0, report.getvalue()
