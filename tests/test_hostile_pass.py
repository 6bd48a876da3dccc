"""tools/hostile_pass.py: its hostile pass over the command line finds no breach of the contract."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

pytestmark = pytest.mark.slow  # every test here starts the command or runs for seconds

TOOL = Path(__file__).resolve().parents[1] / "tools" / "hostile_pass.py"


def test_the_hostile_pass_finds_no_breach_of_the_contract():
    done = subprocess.run([sys.executable, str(TOOL)], capture_output=True, text=True, timeout=900)
    assert done.returncode == 0, done.stdout[-4000:] + done.stderr[-2000:]
    assert done.stdout.strip().splitlines()[-1] == "hostile pass: 0 case(s) broke the contract"
