"""Run the Examples sections of every toponav module's docstrings (the API's documentation must run).

Only modules whose source holds ``>>>`` are imported; a module whose optional dependency is not
installed is skipped with the reason.
"""

from __future__ import annotations

import doctest
import importlib
import pkgutil
from pathlib import Path

import numpy as np
import pytest

import toponav

_ROOT = Path(toponav.__file__).parent


def _modules_with_examples() -> list[str]:
    names = []
    for info in pkgutil.walk_packages([str(_ROOT)], prefix="toponav."):
        path = _ROOT.joinpath(*info.name.split(".")[1:])
        src = path / "__init__.py" if info.ispkg else path.with_suffix(".py")
        if src.is_file() and ">>>" in src.read_text(encoding="utf-8"):
            names.append(info.name)
    return sorted(names)


MODULES = _modules_with_examples()


def test_the_core_modules_have_examples():
    for name in ("toponav.core.se2", "toponav.core.types", "toponav.maps.grid", "toponav.localization.mcl",
                 "toponav.localization.particle_filter", "toponav.localization.field_scoring"):  # fmt: skip
        assert name in MODULES


@pytest.mark.parametrize("name", MODULES)
def test_docstring_examples_run(name):
    try:
        module = importlib.import_module(name)
    except ImportError as exc:  # an optional extra that is not installed
        pytest.skip(f"{name}: {exc}")
    finder = doctest.DocTestFinder(exclude_empty=True)
    runner = doctest.DocTestRunner(optionflags=doctest.ELLIPSIS | doctest.NORMALIZE_WHITESPACE)
    tests = [t for t in finder.find(module, name) if t.examples]
    assert tests, f"{name} mentions >>> but holds no runnable example"
    with np.printoptions(legacy=False):
        for t in tests:
            runner.run(t)
    result = runner.summarize(verbose=False)
    assert result.failed == 0, f"{result.failed} of {result.attempted} examples failed in {name} (see the output)"
