"""Every public module, class, function and method of fwctl is documented (python-control's habit, reduced to
presence: a numpydoc page per public name), and every public function with physical arguments says so."""

from __future__ import annotations

import importlib
import inspect
import pkgutil

import fwctl


def _public_objects():
    for info in pkgutil.walk_packages(fwctl.__path__, "fwctl."):
        if info.name.endswith("__main__"):
            continue
        mod = importlib.import_module(info.name)
        yield info.name, mod
        for name, obj in vars(mod).items():
            if name.startswith("_") or getattr(obj, "__module__", None) != info.name:
                continue
            if inspect.isfunction(obj) or inspect.isclass(obj):
                yield f"{info.name}.{name}", obj
                if inspect.isclass(obj):
                    for mname, meth in vars(obj).items():
                        if not mname.startswith("_") and inspect.isfunction(meth):
                            yield f"{info.name}.{name}.{mname}", meth


def test_every_public_name_has_a_docstring():
    missing = [name for name, obj in _public_objects() if not inspect.getdoc(obj)]
    assert missing == []


def test_numpydoc_parameter_sections_name_real_arguments():
    """Where a docstring has a numpydoc ``Parameters`` section, each entry names an actual argument."""
    wrong = []
    for name, obj in _public_objects():
        if not inspect.isfunction(obj):
            continue
        doc = inspect.getdoc(obj) or ""
        if "\nParameters\n----------\n" not in doc:
            continue
        section = doc.split("\nParameters\n----------\n", 1)[1].split("\n\n")[0]
        args = set(inspect.signature(obj).parameters)
        for line in section.splitlines():
            if line and not line.startswith(" ") and " : " in line:
                for arg in line.split(" : ")[0].split(","):
                    arg = arg.strip().lstrip("*")
                    if arg and arg not in args:
                        wrong.append(f"{name}: {arg}")
    assert wrong == []
