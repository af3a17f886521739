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
BVH_SAH_MIN
    Nodes of at most this many items split at their Morton median instead of by
    binned SAH (0: always SAH; faster builds but 1.5-3x more tests per ray).
BVH_SMALL_NODE_ITEMS
    Levels whose nodes average fewer items use half the SAH bins (15% faster
    build at 1.3M triangles, +0.1% node visits).
BOX_MARGIN
    Stored item and node boxes are widened by this fraction of the items' extent,
    so rounding never makes a box miss a ray that hits its item.
SLAB_EPS, SLAB_EPS32
    Relative slack on ``tfar`` in the float64 slab test, and on ``tfar`` and the
    culling distance in the float32 node tests.
FAR_FRACTION
    A ray whose float32 node tests (tree) or cell walk (grid) would round by more
    than this fraction of ``BOX_MARGIN`` uses float64 tests instead (far origins).
POP_ROUNDS
    Traversal: stack pops per step that skip entries culled by the closest hit.
MAX_CELLS_PER_AXIS
    Upper bound of the uniform grid's resolution per axis.
OCTREE_SPLIT_GAIN
    An octree cell is split only if its children hold at most this fraction of
    its items on average (else splitting no longer separates them).
EVENT_MERGE
    Two crossings of one ray with a mesh closer than this (relative to
    ``max(1, |t|)``) are one crossing found by two triangles sharing an edge.
PAIR_BLOCK
    Ray-triangle pairs per kernel call (the gathered records stay in L2 cache).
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

BVH_SAH_MIN = 0
BVH_SMALL_NODE_ITEMS = 64
BOX_MARGIN = 1e-5
SLAB_EPS = 1e-12
SLAB_EPS32 = 4e-6
FAR_FRACTION = 1e-2
POP_ROUNDS = 2
MAX_CELLS_PER_AXIS = 1024
OCTREE_SPLIT_GAIN = 0.7
EVENT_MERGE = 1e-9
PAIR_BLOCK = 8192

GRID_CELLS_PER_PRIM = 2.0
OCTREE_MAX_DEPTH = 10
OCTREE_LEAF_SIZE = 8

MAX_ARRAY_ELEMENTS = 200_000_000
