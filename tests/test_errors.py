"""One exception base for the package: every exception class sm-drake defines derives from SmDrakeError."""

from __future__ import annotations

import importlib
import inspect
import pkgutil

import sm_drake
from sm_drake.errors import SmDrakeError


def _PackageModules():
    for info in pkgutil.walk_packages(sm_drake.__path__, "sm_drake."):
        if info.name.startswith("sm_drake.kernels._") or info.name.endswith("__main__"):
            continue  # the compiled extension; the command line's entry, which runs it
        yield importlib.import_module(info.name)


def test_every_exception_of_the_package_derives_from_one_base():
    defined = {
        (cls.__module__, cls.__name__): cls
        for module in _PackageModules()
        for _, cls in inspect.getmembers(module, inspect.isclass)
        if issubclass(cls, Exception)
        and not issubclass(cls, Warning)
        and cls.__module__.startswith("sm_drake")
    }
    assert len(defined) >= 15  # the walk found the package's exceptions
    outside = sorted(f"{m}.{n}" for (m, n), cls in defined.items() if not issubclass(cls, SmDrakeError))
    assert outside == []


def test_the_base_keeps_the_built_in_kinds():
    from sm_drake.log.mcap_log import LogWriteError
    from sm_drake.scenario import ScenarioError

    assert issubclass(ScenarioError, ValueError) and issubclass(LogWriteError, OSError)
