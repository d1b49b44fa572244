"""Library figures never switch the caller's matplotlib backend (Blender, Jupyter set their own)."""
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

CHILD = r"""
import sys
import numpy as np
import matplotlib
matplotlib.use("pdf")
from pcrecon.deviation.report import heatmap_png, histogram_png
rng = np.random.default_rng(0)
xyz = rng.uniform(0, 5, (500, 3))
d = rng.normal(0, 0.004, 500)
for png in (heatmap_png(xyz, d, 0.01), histogram_png(d, 0.01)):
    assert png[:8] == b"\x89PNG\r\n\x1a\n", png[:8]
print(matplotlib.get_backend(), "matplotlib.pyplot" in sys.modules)
"""


def test_figures_keep_the_callers_backend():
    out = subprocess.run([sys.executable, "-c", CHILD], capture_output=True, text=True, cwd=ROOT,
                         check=True).stdout.split()
    assert out == ["pdf", "False"]


def test_no_library_module_selects_a_backend():
    offenders = [str(p.relative_to(ROOT)) for p in (ROOT / "pcrecon").rglob("*.py")
                 if "matplotlib.use(" in p.read_text() or "import matplotlib.pyplot" in p.read_text()]
    assert offenders == []
