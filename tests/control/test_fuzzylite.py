"""What a real client computes from our .fis files: Debian's fuzzylite 6 CLI on the shipped ones.

fuzzylite, like MATLAB's evalfis, evaluates a raw input without clipping it into the range,
so the exported shoulders must carry the controller's saturation beyond the range.
"""

from __future__ import annotations

import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest

from testbed.control.files import gfs_from_dict
from testbed.control.fis.matlab import parse_matlab_fis, to_matlab_fis
from testbed.control.genome import fis_pair, structures

from _support import REPO

FUZZYLITE = shutil.which("fuzzylite")
pytestmark = pytest.mark.skipif(FUZZYLITE is None, reason="fuzzylite CLI not installed "
                                "(apt-get install fuzzylite; scripts/setup.sh does)")


def _fuzzylite(fis_text: str, x: np.ndarray, names: list[str], tmp: Path) -> np.ndarray:
    """fuzzylite's outputs for rows of x: .fis -> FLL (centroid on 20,000 points) -> FLD."""
    fis, fll, fld, out = tmp / "f.fis", tmp / "f.fll", tmp / "in.fld", tmp / "out.fld"
    fis.write_text(fis_text)
    subprocess.run([FUZZYLITE, "-i", str(fis), "-if", "fis", "-o", str(fll), "-of", "fll",
                    "-decimals", "17"], check=True, capture_output=True)
    text = fll.read_text()
    assert "Centroid 100" in text  # the format cannot carry a resolution: edit the FLL
    fll.write_text(text.replace("Centroid 100", "Centroid 20000"))
    fld.write_text(" ".join(names) + "\n" + "\n".join(" ".join(repr(float(v)) for v in row)
                                                      for row in x) + "\n")
    subprocess.run([FUZZYLITE, "-i", str(fll), "-if", "fll", "-o", str(out), "-of", "fld",
                    "-d", str(fld), "-decimals", "12", "-dheader", "false", "-dinputs",
                    "false"], check=True, capture_output=True)
    return np.loadtxt(out, ndmin=2)


@pytest.mark.parametrize("which", [0, 1], ids=["fis1_target", "fis2_obstacle"])
def test_fuzzylite_computes_what_the_controller_computes(which: int, tmp_path: Path) -> None:
    """Inputs inside the ranges and up to two ranges beyond each side: fuzzylite's outputs
    agree with ours to 1e-3 (its centroid samples; ours is exact)."""
    path = REPO / "models" / ("fis1_target.fis", "fis2_obstacle.fis")[which]
    text = path.read_text()
    import json

    ctrl = gfs_from_dict(json.loads((REPO / "models" / "controller.json").read_text()), "x")
    fis = fis_pair(ctrl.genomes[0], ctrl.universes)[which]
    assert to_matlab_fis(fis, path.stem) == text  # the shipped file is the controller's
    structure = structures(ctrl.universes)[which]
    lo = np.array([v.lo for v in structure.inputs])
    hi = np.array([v.hi for v in structure.inputs])
    rng = np.random.default_rng(which)
    x = lo - 2 * (hi - lo) + rng.random((400, 2)) * 5 * (hi - lo)
    x[:8] = [lo, hi, lo - 2 * (hi - lo), hi + 2 * (hi - lo), [lo[0], hi[1]], [hi[0], lo[1]],
             (lo + hi) / 2, [hi[0] * 1.5, lo[1] - 0.5]]
    ours = fis.evaluate(x)
    theirs = _fuzzylite(text, x, [v.name for v in structure.inputs], tmp_path)
    assert theirs.shape == ours.shape
    assert np.isfinite(theirs).all()  # every input fires a rule, as in the controller
    np.testing.assert_allclose(theirs, ours, rtol=0, atol=1e-3)
    back = parse_matlab_fis(text)  # and it still reads back to the same FIS
    np.testing.assert_array_equal(back.evaluate(x), ours)
