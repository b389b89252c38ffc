"""The Python examples run headless and write their plots."""
import subprocess
import sys
from pathlib import Path

import pytest

EXAMPLES = Path(__file__).resolve().parents[2] / "examples" / "python"


@pytest.mark.parametrize("script", ["plan_and_plot.py", "catch_and_plot.py"])
def test_example_runs_and_writes_its_plot(script, tmp):
    out = tmp / "plot.png"
    p = subprocess.run([sys.executable, str(EXAMPLES / script), "--out", str(out)], capture_output=True, text=True)
    assert p.returncode == 0, p.stderr
    assert out.stat().st_size > 10_000 and out.read_bytes()[:4] == b"\x89PNG"
    assert "wrote" in p.stdout
