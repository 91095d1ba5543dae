"""The docstrings' examples run as doctests, against the installed package."""

import doctest
import inspect

import numpy as np

import sans
import sans._api
import sans._sans


def public_objects():
    """The package, its modules, and every public class, function and method."""
    seen = [("sans", sans), ("sans._api", sans._api)]
    for name in sans.__all__:
        obj = getattr(sans, name)
        if inspect.isclass(obj) or callable(obj):
            seen.append((f"sans.{name}", obj))
            if inspect.isclass(obj):
                for attr, member in vars(obj).items():
                    if not attr.startswith("_") and getattr(member, "__doc__", None):
                        seen.append((f"sans.{name}.{attr}", member))
    return seen


def test_docstring_examples_pass():
    finder = doctest.DocTestFinder(recurse=False)
    runner = doctest.DocTestRunner(optionflags=doctest.ELLIPSIS | doctest.NORMALIZE_WHITESPACE)
    tests = []
    for name, obj in public_objects():
        tests.extend(finder.find(obj, name, globs={"sans": sans, "np": np}))
    examples = sum(len(t.examples) for t in tests)
    for t in tests:
        runner.run(t)
    result = runner.summarize(verbose=False)
    assert result.failed == 0
    # Fields, scenarios, runs, sweeps and behaviours all carry examples.
    assert examples >= 30, examples
    named = {t.name for t in tests if t.examples}
    for must in ("sans.Field", "sans.Scenario.replace", "sans.run", "sans.sweep", "sans.register_behavior"):
        assert must in named, (must, sorted(named))


def test_every_public_name_is_documented():
    for name, obj in public_objects():
        assert (obj.__doc__ or "").strip(), name
