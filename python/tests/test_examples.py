"""The examples run as given and do their job: the OpenCV pipeline finds
markers and edges in images rendered from a sample's truth and tracks far
better than calibration only; the plot script writes its figure.

They need OpenCV's and matplotlib's Python packages: the test command
installs them and sets LUMPED_REQUIRE_EXAMPLES=1, so that there a missing
package fails instead of skipping."""

import os
import pathlib
import re
import subprocess
import sys

import pytest

from conftest import sequence_path

EXAMPLES = pathlib.Path(__file__).resolve().parents[1] / "examples"


def need(module):
    if os.environ.get("LUMPED_REQUIRE_EXAMPLES") == "1":
        __import__(module)
    else:
        pytest.importorskip(module)


def run(*args):
    return subprocess.run([sys.executable, *map(str, args)], check=True, capture_output=True, text=True).stdout


@pytest.mark.parametrize("stem", ["psm_stationary_seed1", "psm_stationary_seed2"])
def test_opencv_pipeline_tracks_from_rendered_images(stem, tmp_path):
    need("cv2")
    out = run(EXAMPLES / "opencv_pipeline.py", sequence_path(stem), tmp_path, 500)
    frames = [l for l in out.splitlines() if " markers " in l]
    assert len(frames) == 140
    assert sum("lines 0/0" not in l for l in frames) > 20, "edges found in too few frames"
    mm, deg = map(float, re.search(r"^converged (\S+) (\S+)$", out, re.M).groups())
    cal_mm, cal_deg = map(float, re.search(r"^calibration only (\S+) (\S+)$", out, re.M).groups())
    assert mm < cal_mm / 3 and deg < cal_deg / 2, out[-300:]
    png = (tmp_path / "overlay.png").read_bytes()
    assert len(png) > 1000 and png.startswith(b"\x89PNG\r\n\x1a\n")


def test_replay_plot_writes_the_figure(tmp_path):
    need("matplotlib")
    png = tmp_path / "errors.png"
    out = run(EXAMPLES / "replay_plot.py", sequence_path("psm_stationary_seed1"), png, 300, 2)
    errors = {m.group(1).strip(): float(m.group(2)) for m in re.finditer(r"^(.+?) converged (\S+) mm", out, re.M)}
    assert set(errors) == {"calibration only", "lumped", "lumped-joints", "all-unknowns"}, out
    assert all(errors[m] < errors["calibration only"] / 3 for m in ("lumped", "lumped-joints", "all-unknowns")), errors
    assert png.read_bytes().startswith(b"\x89PNG\r\n\x1a\n")
