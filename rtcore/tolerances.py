"""Every tolerance and tunable of rtcore, in one place (lecture §5 and §15).

Threshold
    The lecture's intersection threshold (§5): ``|x| < Threshold`` counts as zero
    (a ray parallel to a plane), a root counts as "in front" only when it is
    ``> Threshold``, and a secondary ray leaving a hit point ``P`` along ``R``
    starts at ``P + R * Threshold``.
SPAWN_RULE
    How secondary rays are offset: ``"lecture"`` (``P + R * Threshold``) or
    ``"scaled"`` (an offset proportional to the magnitude of ``P``, so that it
    stays a few ulps wide at any distance from the origin; see
    :func:`rtcore.spawn.spawn_offset`). The default is ``"scaled"``: it has no
    self-hits from 1e-6 to 1e6 (docs/robustness.md), where the lecture's fixed
    step fails on up to a fifth of grazing rays at 1e6.
SCALED_OFFSET_ULPS
    For the ``"scaled"`` rule: the offset is this many float64 ulps of the largest
    coordinate of the hit point (and never below ``SCALED_OFFSET_FLOOR``).
    Measured (tests/test_spawn.py, docs/robustness.md): 64 ulps still self-hits
    on spheres and quadrics, 256 on one paraboloid in 100,000; 1024 gave 0.
SCALED_OFFSET_FLOOR
    Absolute smallest offset, for hit points near the origin whose rounding comes
    from larger numbers (1e-12: below a millionth of an object 1e-6 across).
BVH_LEAF_SIZE, BVH_BINS
    Largest leaf of the bottom-level BVH, and SAH bin count.
TOP_LEVEL_DIRECT
    Scenes with at most this many objects skip the top-level tree: each object's
    box is tested against the rays directly (cheaper than a tree over so few).
TRACE_CHUNK
    Rays traced together per chunk (memory is bounded by this, not the image).
TILE_SIZE
    Tile edge in pixels for rendering (progress, cancel and processes work per tile).
GRID_CELLS_PER_PRIM
    Target cells per primitive for the uniform grid (resolution ~ (k N)^(1/3) per axis).
OCTREE_MAX_DEPTH, OCTREE_LEAF_SIZE
    Octree subdivision limits.
MAX_ARRAY_ELEMENTS
    Largest array a scene file may hold (refused beyond, before it is loaded).
"""

Threshold = 1e-6

SPAWN_RULE = "scaled"
SCALED_OFFSET_ULPS = 1024.0
SCALED_OFFSET_FLOOR = 1e-12

BVH_LEAF_SIZE = 8
BVH_BINS = 16
TOP_LEVEL_DIRECT = 16
TRACE_CHUNK = 32768
TILE_SIZE = 128

GRID_CELLS_PER_PRIM = 2.0
OCTREE_MAX_DEPTH = 10
OCTREE_LEAF_SIZE = 8

MAX_ARRAY_ELEMENTS = 200_000_000
