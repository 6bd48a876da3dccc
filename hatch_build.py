"""Builds the compiled kernels (sm_drake/kernels/_kernels.c) when pip installs the package.

One C file against Python's C API alone (no numpy headers), compiled by the
compiler Python was built with, without fast-math and without contracting
a * b + c into fused multiply-adds, so that the kernels round as the numpy
reference does wherever their operation order matches it. An editable
install (``pip install -e .``) puts the extension beside its source; a wheel
carries it in ``sm_drake/kernels``.
"""

from __future__ import annotations

import os
import shlex
import subprocess
import sysconfig
from pathlib import Path

from hatchling.builders.hooks.plugin.interface import BuildHookInterface

SOURCE = Path("sm_drake/kernels/_kernels.c")
FLAGS = ["-O2", "-std=c99", "-fPIC", "-shared", "-fno-fast-math", "-ffp-contract=off"]


def BuildKernels(root: Path) -> Path:
    """Compiles the extension into the source tree; returns its path."""
    target = root / SOURCE.with_name("_kernels" + sysconfig.get_config_var("EXT_SUFFIX"))
    compiler = shlex.split(sysconfig.get_config_var("CC") or "cc")
    include = sysconfig.get_paths()["include"]
    built = target.with_name(target.name + ".part")
    command = [*compiler, *FLAGS, f"-I{include}", str(root / SOURCE), "-o", str(built), "-lm"]
    subprocess.run(command, check=True)
    os.replace(built, target)  # a new file: a process that loaded the old one keeps it
    return target


class CustomBuildHook(BuildHookInterface):
    def initialize(self, version, build_data):
        target = BuildKernels(Path(self.root))
        build_data["pure_python"] = False
        build_data["infer_tag"] = True
        if version != "editable":
            build_data["force_include"][str(target)] = str(target.relative_to(self.root))
