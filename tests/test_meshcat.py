"""Drake's Meshcat beside Foxglove: the saved replay page renders the robot in a real browser."""

from __future__ import annotations

import os
import shutil
import subprocess

import matplotlib.image
import numpy as np
import pytest
from conftest import cli

pytestmark = pytest.mark.slow  # every test here starts the command or runs for seconds

CHROMIUM = shutil.which("chromium")
# .ci/run installs Debian's chromium and sets this, so CI cannot skip the test.
REQUIRED = os.environ.get("SM_DRAKE_REQUIRE_CHROMIUM") == "1"


def _screenshot(page, png, profile):
    subprocess.run(
        [
            CHROMIUM,
            "--headless",
            "--no-sandbox",
            "--disable-gpu",
            "--use-gl=angle",
            "--use-angle=swiftshader",
            "--enable-unsafe-swiftshader",
            "--disable-quic",
            "--no-first-run",
            "--disable-background-networking",
            "--disable-component-update",
            "--disable-sync",
            f"--user-data-dir={profile}",
            "--window-size=800,600",
            "--virtual-time-budget=8000",
            f"--screenshot={png}",
            f"file://{page}",
        ],
        capture_output=True,
        timeout=180,
        check=True,
    )


def _coloured_fraction(png) -> float:
    """Share of pixels with a clear colour; Meshcat's empty scene is grey."""
    image = matplotlib.image.imread(png)[..., :3]
    return float(((image.max(axis=2) - image.min(axis=2)) > 0.25).mean())


@pytest.mark.skipif(CHROMIUM is None and not REQUIRED, reason="Debian's chromium is not installed")
def test_html_replay_page_renders_the_robot(tmp_path):
    page = tmp_path / "replay.html"
    result = cli("run", "--no-log", "--html", str(page), "--set", "simulation.duration_max=0.5")
    assert result.returncode == 1, result.stderr  # half a second does not finish the task
    assert f"replay page: {page}" in result.stdout
    text = page.read_text()
    assert "<html" in text.lower() and len(text) > 500_000  # three.js inlined: self-contained
    assert 'src="http' not in text  # no script or image fetched from the network
    shot = tmp_path / "shot.png"
    _screenshot(page, shot, tmp_path / "profile")
    assert _coloured_fraction(shot) > 0.01, "the page shows no robot"


@pytest.mark.skipif(CHROMIUM is None and not REQUIRED, reason="Debian's chromium is not installed")
def test_an_empty_meshcat_page_is_grey(tmp_path):
    """The measure can fail: Meshcat with nothing in it has no coloured pixels."""
    from pydrake.geometry import StartMeshcat

    meshcat = StartMeshcat()
    page = tmp_path / "empty.html"
    page.write_text(meshcat.StaticHtml())
    shot = tmp_path / "empty.png"
    _screenshot(page, shot, tmp_path / "profile")
    assert _coloured_fraction(shot) < 0.002
    assert np.isfinite(_coloured_fraction(shot))


def test_a_run_with_meshcat_is_the_run_without_it():
    """Meshcat publishes on the tick grid: no integration step of its own, so every signal is the
    same to the bit with and without it."""
    from pydrake.geometry import StartMeshcat

    from sm_drake.load import LoadScenario
    from sm_drake.log.meshcat import MeshcatPeriod
    from sm_drake.run.simulate import simulate

    assert MeshcatPeriod(0.0005) == 64 * 0.0005
    scenario = LoadScenario(overrides=["simulation.duration_max=1.5"])
    plain = simulate(scenario)
    drawn = simulate(scenario, meshcat=StartMeshcat())
    np.testing.assert_array_equal(plain.t, drawn.t)
    for block, signals in plain.signals.items():
        for name, values in signals.items():
            np.testing.assert_array_equal(values, drawn.signals[block][name], err_msg=f"{block}.{name}")
