"""Camera rays of glTF files whose data passes see one side (single-sided materials) or none:
the item buffer against the traversal, side by side in one run (session 10).

Before session 10 the item buffer stepped aside whenever an object's ``data_faces`` was not
``"both"`` (:mod:`rtcore.see_through`): most glTF files have single-sided materials, so their
camera rays took the traversal. Now the item buffer finds the nearest hits and the data passes
look past the faces they see through from there; ``camera_rays="traverse"`` is what those files
got before. For each file of the first probe set (``/work/team/unseen``, never committed; the
files are skipped when absent) whose scene hides some faces: ``render()`` of ``passes`` at 320 px
wide (the file's aspect), two workers, both ways alternated, medians of ``repeat`` (the first run
of each, which builds the traversal's structures, not counted), and ``same``: every pass equal.

Row fields: ``file``, ``size``, ``triangles``, ``faces`` (data faces -> objects), ``passes``,
``item_buffer_s``, ``traverse_s`` (wall medians), ``speedup`` (``traverse_s / item_buffer_s``),
``same`` (bool).

    python bench/item_buffer_sides.py [--quick]     # writes bench/results/item_buffer_sides.json
"""

from __future__ import annotations

import json
import os
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
PROBE = Path("/work/team/unseen")
FILES = ("gltf_01_alpha_mask", "gltf_01_sphere", "gltf_01_textured_sphere", "gltf_03_all_animations",
         "gltf_05_metallic_sphere_light", "gltf_05_node_material", "gltf_24_vertex_colors", "gltf_02_node_hierarchy")
PASSES = (("index", "depth"), ("combined", "index", "depth"))


def measure(log, files=FILES, repeat: int = 3, width: int = 320) -> list[dict]:
    from rtcore import itembuffer, render, see_through
    from rtcore_blender.headless import scenes

    rows = []
    for name in files:
        path = PROBE / f"{name}.blend"
        if not path.exists():
            continue
        scene, camera, _ = scenes.load_blend(str(path), width=width)
        if not see_through.hides_any(scene):
            continue
        faces = {}
        for obj in scene.objects:
            faces[obj.data_faces] = faces.get(obj.data_faces, 0) + 1
        for passes in PASSES:
            times, images = {"item-buffer": [], "traverse": []}, {}
            for k in range(repeat + 1):  # (the first of each: warm-up)
                for way in times:
                    began = time.perf_counter()
                    images[way] = render(scene, camera, passes, workers=2, camera_rays=way)
                    if k:
                        times[way].append(time.perf_counter() - began)
            same = all(np.array_equal(images["item-buffer"][p], images["traverse"][p], equal_nan=True) for p in passes)
            row = {"file": name, "size": [camera.width, camera.height], "triangles": itembuffer.triangles(scene),
                   "faces": faces, "passes": list(passes), "item_buffer_s": float(np.median(times["item-buffer"])),
                   "traverse_s": float(np.median(times["traverse"])), "same": bool(same)}
            row["speedup"] = row["traverse_s"] / row["item_buffer_s"]
            log(f"{name} {'+'.join(passes)}: item buffer {row['item_buffer_s']:.3f} s, traversal "
                f"{row['traverse_s']:.3f} s (x{row['speedup']:.2f}), same: {same}")
            rows.append(row)
    return rows


if __name__ == "__main__":
    sys.path.insert(0, str(ROOT))
    quick = "--quick" in sys.argv
    found = measure(print, FILES[:3] if quick else FILES, repeat=1 if quick else 3)
    from rtcore.io.atomic import atomic_open

    with atomic_open(ROOT / "bench" / "results" / "item_buffer_sides.json", "w") as f:
        f.write(json.dumps({"machine": f"{os.uname().machine}, {os.cpu_count()} CPUs", "rows": found}, indent=1))
