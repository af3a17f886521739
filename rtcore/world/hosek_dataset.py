"""The Hosek–Wilkie sky model's XYZ coefficients as Blender ships them (``hosek_xyz.npz``).

Hosek and Wilkie's "An Analytic Model for Full Spectral Sky-Dome Radiance" (SIGGRAPH 2012),
version 1.4a of their sample implementation, XYZ colour-space dataset ("Sep 9 pattern / Aug 23
mean"), © 2012–2013 Lukas Hosek and Alexander Wilkie, BSD-3-Clause. Cycles compiles it from
``third_party/sky/source/sky_hosek_data.h`` (Blender 5.x; Blender 4.x's
``sky_model_data.h`` holds the same numbers): per channel X, Y, Z an array
``datasetXYZ{1,2,3}`` of 2 albedos × 10 turbidities × 6 Bézier control points × 9 parameters
and an array ``datasetXYZRad{1,2,3}`` of 2 × 10 × 6 radiances.

The ``.npz`` beside this module was written by::

    git --git-dir=/work/.mirror/blender+cycles/repo show \\
        97dbe6f57cdf4ede2d2b75ebdda507c8712edb7a:third_party/sky/source/sky_hosek_data.h > sky_hosek_data.h
    python -m rtcore.world.hosek_dataset sky_hosek_data.h

(the Cycles repository at that commit; the arrays are the header's doubles, unchanged, in the
header's order). :func:`parse_header` is the whole of the conversion.
"""

from __future__ import annotations

import re
import sys
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

#: Where the arrays are kept, beside this module
DATASET_PATH = Path(__file__).with_name("hosek_xyz.npz")
#: (albedos, turbidities, control points, parameters) of ``config`` and of ``radiance`` (no parameters)
CONFIG_SHAPE, RADIANCE_SHAPE = (2, 10, 6, 9), (2, 10, 6)

_ARRAY = re.compile(r"static\s+const\s+double\s+(\w+)\s*\[\s*\]\s*=\s*\{(.*?)\};", re.S)
_NUMBER = re.compile(r"[-+]?\d+\.\d*(?:[eE][-+]?\d+)?")


def parse_header(text: str) -> dict[str, NDArray]:
    """``{"config": (3, 2, 10, 6, 9), "radiance": (3, 2, 10, 6)}`` float64 arrays of the XYZ
    channels read from the text of Cycles' ``sky_hosek_data.h`` (comments dropped)."""
    text = re.sub(r"//[^\n]*", "", text)
    arrays = {name: np.array([float(v) for v in _NUMBER.findall(body)]) for name, body in _ARRAY.findall(text)}
    try:
        config = np.stack([arrays[f"datasetXYZ{k}"].reshape(CONFIG_SHAPE) for k in (1, 2, 3)])
        radiance = np.stack([arrays[f"datasetXYZRad{k}"].reshape(RADIANCE_SHAPE) for k in (1, 2, 3)])
    except (KeyError, ValueError) as exc:
        raise ValueError(f"hosek dataset: the header does not hold the XYZ arrays as expected ({exc})") from None
    return {"config": config, "radiance": radiance}


def load() -> dict[str, NDArray]:
    """The dataset of :data:`DATASET_PATH` (``config`` (3, 2, 10, 6, 9), ``radiance`` (3, 2, 10, 6))."""
    with np.load(DATASET_PATH) as data:
        return {"config": data["config"], "radiance": data["radiance"]}


def main(argv: list[str]) -> int:
    if len(argv) != 1:
        print("usage: python -m rtcore.world.hosek_dataset path/to/sky_hosek_data.h", file=sys.stderr)
        return 2
    arrays = parse_header(Path(argv[0]).read_text())
    np.savez_compressed(DATASET_PATH, **arrays)
    print(f"{DATASET_PATH}: config {arrays['config'].shape}, radiance {arrays['radiance'].shape}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:]))
