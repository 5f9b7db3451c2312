"""The example scripts run as a user would run them."""

import subprocess
import sys
from pathlib import Path

EXAMPLES = Path(__file__).resolve().parent.parent / "examples"


def test_quickstart(tmp_path):
    out = tmp_path / "qs"
    proc = subprocess.run([sys.executable, str(EXAMPLES / "quickstart.py"), str(out)],
                          capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr
    assert "Lambda" in proc.stdout
    for name in ("run.h5", "summary.json", "pattern.png", "snapshots.png", "pressure.png",
                 "lambda.png"):
        assert (out / name).stat().st_size > 0, name
