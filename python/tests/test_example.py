"""examples/fig4.py, the notebook-style script that redraws Fig. 4 from a scan folder, runs on a
small scan and says what it drew."""

import os
import subprocess
import sys

import granhcs

EXAMPLE = os.path.join(os.path.dirname(__file__), "..", "..", "examples", "fig4.py")


def test_the_fig4_example_redraws_a_scan_folder(tmp_path):
    granhcs.scan(tmp_path / "scan", e=0.25, phi=[0.1], l_over_d=[9, 10], replicas=2, cpp=30, progress=False)
    p = subprocess.run(
        [sys.executable, EXAMPLE, str(tmp_path / "scan"), str(tmp_path / "fig4.png")],
        capture_output=True,
        text=True,
    )
    assert p.returncode == 0, p.stderr
    assert "e = 0.25: critical L/d per mode" in p.stdout
    assert "phi = 0.1" in p.stdout and "vortex" in p.stdout and "cluster" in p.stdout
    try:
        import matplotlib  # noqa: F401
    except ImportError:
        assert "matplotlib is not installed" in p.stdout
    else:
        assert (tmp_path / "fig4.png").stat().st_size > 1000
