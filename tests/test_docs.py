"""The README's examples run as written."""

from __future__ import annotations

import re
from pathlib import Path

README = Path(__file__).resolve().parents[1] / "README.md"


def test_readme_python_examples_run():
    blocks = re.findall(r"```python\n(.*?)```", README.read_text(), flags=re.DOTALL)
    assert blocks, "README.md has no Python example"
    for block in blocks:
        namespace: dict = {}
        exec(compile(block, str(README), "exec"), namespace)
    # The example's tcp at the paper's q(0) is p_ref(0) - e_p(0) within 1 mm.
    assert abs(namespace["p"] - [0.7318, -0.2501, 0.0766]).max() < 1e-3


def test_readme_quick_start_is_two_make_targets():
    text = README.read_text()
    quick_start = text.split("## Quick start", 1)[1].split("##", 1)[0]
    (block,) = re.findall(r"```sh\n(.*?)```", quick_start, flags=re.DOTALL)
    commands = [line.split("#")[0].strip() for line in block.splitlines() if line.strip()]
    assert commands == ["make run", "make test"]
    ci = (README.parent / ".ci" / "run").read_text()
    assert "make test" in ci


def test_the_readme_library_snippet_is_the_tested_example():
    """The snippet that composes the blocks is examples/tap_any_signal.py's own code, which
    tests/test_examples.py runs."""
    blocks = re.findall(r"```python\n(.*?)```", README.read_text(), flags=re.DOTALL)
    example = (README.parent / "examples" / "tap_any_signal.py").read_text()
    composing = [block for block in blocks if "AddTrackingControl" in block]
    assert composing and all(block in example for block in composing)
