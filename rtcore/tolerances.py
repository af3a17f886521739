"""Every tolerance and tunable of rtcore, in one place (lecture §5 and §15).

One ``#:`` line (or a few) above each value says what it is, its unit, and what
was measured to choose it. Modules read them as ``tolerances.NAME`` when they
run, never copy them at import, so a value set here (or monkeypatched in a test)
takes effect on the next call.
"""

# -- the lecture's threshold and secondary-ray offsets (§5, docs/robustness.md) --------

#: The lecture's intersection threshold (§5), in scene units: ``|x| < Threshold`` is zero
#: (a ray parallel to a plane), a root is "in front" only when ``> Threshold``, and the
#: ``"lecture"`` spawn rule starts a secondary ray at ``P + R * Threshold``.
Threshold = 1e-6

#: How secondary rays are offset, ``"lecture"`` (``P + R * Threshold``) or ``"scaled"``
#: (:func:`rtcore.spawn.spawn_offset`, a few ulps of ``|P|`` at any distance). Measured
#: (docs/robustness.md): "scaled" has no self-hits from 1e-6 to 1e6, "lecture" fails on up
#: to a fifth of grazing rays at 1e6.
SPAWN_RULE = "scaled"
#: ``"scaled"`` offset, in float64 ulps of the hit point's largest coordinate. Measured
#: (tests/test_spawn.py): 64 ulps still self-hit on spheres and quadrics, 256 on one
#: paraboloid in 100,000; 1024 gave none.
SCALED_OFFSET_ULPS = 1024.0
#: Smallest ``"scaled"`` offset, in scene units, for hit points near the origin whose
#: rounding comes from larger numbers (below a millionth of an object 1e-6 across).
SCALED_OFFSET_FLOOR = 1e-12

# -- rendering ------------------------------------------------------------------------------

#: Rays traced together per chunk (count); memory is bounded by this, not by the image.
#: Measured (docs/benchmarks.md, PERF.md): 16k-128k flat, 8k 1.4x slower.
TRACE_CHUNK = 32768
#: Tile edge in pixels (progress, cancel, the seeds of samples and the Blender display go per
#: tile; worker processes per batch of tiles).
TILE_SIZE = 128
#: Primary rays (count) of a block of neighbouring tiles cast in one trace call
#: (render.tile_batches): issue 13, one call per 128 px tile (16k rays) cost 1.2-1.3x the frame
#: traced at once at 1.3M triangles (per-ray traversal: twice the steps of a frame); 2x2 such tiles 1.0x.
TILE_BATCH_RAYS = 65536
#: Fewest batches of tiles (count) per worker process, so that processes share a frame evenly.
TILE_BATCHES_PER_WORKER = 4
#: Scenes with at most this many objects (count) skip the top-level tree: each object's
#: box is tested against the rays directly, cheaper than a tree over so few (not tuned).
TOP_LEVEL_DIRECT = 16
#: Largest leaf (count) of a BVH over the objects' boxes: each (ray, object) pair is then
#: found by about one box test (measured, 240 and 10,000 instance boxes, 320x240 camera
#: rays: leaves of 1-2 halve the top level's time against the triangles' 8).
TOP_LEVEL_LEAF_SIZE = 2

# -- groups of instances of one shared shape (instances.py) -------------------------------

#: Objects sharing one leaf shape (at one chain depth) are traced as a group from this many on.
GROUP_MIN = 2
#: (ray, instance) pairs per call of the leaf's query (bounds the gathered temporaries).
GROUP_CHUNK = 1 << 17
#: Rounds of pairs by box entry (count): each ray's first box entered, second, ..., then all
#: the rest in one more round; each round is culled by the hits of those before (measured,
#: 240 instances of the benchmarks' .blend scene, 640x360: pairs traced 353k, 270k, 266k with 1, 2, 3).
ENTRY_ROUNDS = 3
#: Relative loosening of the closest-hit cull: a ray's later pairs are traced up to
#: ``t + |t| * CULL_SLACK`` (the cull is an economy; the tie rule decides).
CULL_SLACK = 1e-9

# -- camera rays through the item buffer (rtcore/itembuffer) --------------------------------

#: (pixel, triangle) pairs (count) evaluated per broadcast of the item buffer's edge functions
#: (the prototype's measured optimum: 64k pairs keep the temporaries in cache).
ITEM_BUFFER_PAIRS_CHUNK = 1 << 16
#: Triangles (count) projected at once (members of a batch of instances times the mesh's faces).
ITEM_BUFFER_TRIANGLES_CHUNK = 1 << 17
#: Triangles (count) of a cluster of the item buffer's camera-independent build (runs of a
#: mesh's triangles in Morton order; the prototype's 128).
ITEM_BUFFER_CLUSTER_SIZE = 128
#: Slices of a chunk's triangles, nearest first, each culled against the sure depths the ones
#: before it left (a max-depth pyramid: the prototype measured 15-50% fewer pairs with ~3).
ITEM_BUFFER_DEPTH_BATCHES = 3
#: Fewest triangles (count) of a depth batch for which the max-depth pyramid is built to cull
#: them (the pyramid costs about a pass over the image).
ITEM_BUFFER_CULL_MIN = 4096
#: Most waves (count) the item buffer's members (instances, rows of instance arrays) go in,
#: nearest first, each culled by the sure depths of the waves before it (rtcore/itembuffer/members.py).
ITEM_BUFFER_WAVES = 16
#: Fewest triangles (count) of such a wave (a frame of fewer goes in one wave).
ITEM_BUFFER_WAVE_TRIANGLES = 1 << 17
#: Vertical strips (count) of a frame per worker process when the item buffer runs on several
#: (rtcore/itembuffer/strips.py): each strip repeats the members' projection, more even the load.
ITEM_BUFFER_STRIPS_PER_WORKER = 1
#: Fewest triangles (count, instances counted) of a frame the item buffer splits over the
#: workers: below, one process (demo, 37k triangles at 1280x720: 1.4 s CPU in one process, 1.8-2.0
#: on two, the hits' way back included; measured on a machine at load 13-25).
ITEM_BUFFER_STRIPS_MIN_TRIANGLES = 1_000_000
#: Fewest pixels (count) of a frame of camera rays alone that :func:`rtcore.render.render` renders
#: on forked workers in strips, each its strip's item-buffer frame and tiles (below: one process,
#: the workers' fork and the tiles' way back cost more than they save).
ITEM_BUFFER_STRIP_FRAMES_MIN_PIXELS = 1 << 17
#: ``camera_rays="auto"`` takes the item buffer while the frame has at most this many
#: triangles (instances counted) per pixel of the region, the traversal beyond: the item
#: buffer's cost is per triangle per frame. Measured side by side (the item-buffer benchmark, 23 Dec,
#: machine at load 40-70): 1.6-5.8x faster than the BVH at 0.09-1.4 triangles a pixel (ico-80k,
#: rock-330k, terrain-339k at both sizes, ico-1.3M at 1280x720), 0.9x at 4.3 (ico-1.3M at 640x480).
ITEM_BUFFER_MAX_TRIANGLES_PER_PIXEL = 3.0

# -- shadow rays through the light buffer (rtcore/lightbuffer/) ----------------------------

#: Most cells (count) along a side of each of the light buffer's six faces.
LIGHT_BUFFER_MAX_CELLS = 512
#: ``shadow_rays="auto"`` takes the light buffer while its cells not covered list at most this
#: many triangles per shadow ray (on average), the traversal beyond. Measured (the light-buffer
#: benchmark, 23 Dec, machine loaded): at 14 listed a ray (the demo's point light, 640x480) the light buffer's
#: query takes 0.39 of the traversal's CPU time; a pair costs ~0.1-0.3 µs, a traversed ray ~4 µs.
LIGHT_BUFFER_MAX_PAIRS = 24.0
#: ``shadow_rays="auto"`` builds no light buffer or sun grid over more triangles (instances
#: counted) than this: ~400 bytes a triangle (corners, edge planes, lists), the traversal instead.
LIGHT_BUFFER_AUTO_TRIANGLES = 2_000_000
#: Entries (count) of each shadow ray's list tested in a first round; only the rays they leave
#: open test the rest (an any-hit query stops at its first hit).
LIGHT_BUFFER_FIRST_ROUND = 3
#: Most triangles (count) near the light (within the distance its rays' strays allow) the light
#: buffer tests every ray against; beyond (a soft light's samples), its rays take the traversal.
LIGHT_BUFFER_MAX_NEAR = 64
#: Shadow-ray pairs (count) the light buffer makes and decides at once (the gathered rows stay
#: in cache).
LIGHT_BUFFER_CHUNK = 1 << 14
#: The light buffer's world-space verdict on a pair is sure when its edge functions and its
#: ``t`` clear their bounds by this much relative to the coordinates' magnitude (times the
#: transform's condition number): about 4.5e6 float64 epsilons, far beyond the rounding of
#: either test; the pairs within it are re-tested by the mesh's own test.
LIGHT_BUFFER_EXACT_MARGIN = 1e-9
#: Largest ``|D/|D| - w|`` (about the angle, radians) of a shadow ray the sun's grid takes
#: (a soft sun's samples); beyond, its rays take the traversal.
LIGHT_BUFFER_SUN_STRAY = 0.02
#: ``shadow_rays="auto"`` takes the sun's grid while its cells list at most this many triangles
#: per ray (on average): a sun pair costs more (exact edge functions, the own face re-tested).
#: Measured (23 Dec, machine loaded): the demo under a hard sun at 320x240, 3.1 listed a ray,
#: takes 0.61 of the traversal's CPU time; its soft sun (13 listed, strays spanning cells) 1.2-1.8x.
LIGHT_BUFFER_SUN_MAX_PAIRS = 8.0

# -- the structures' conservative box tests (accel/_slab.py) --------------------------------

#: Widening of stored item and node boxes, as a fraction of the items' extent
#: (dimensionless), so rounding never makes a box miss a ray that hits its item.
BOX_MARGIN = 1e-5
#: Relative slack on ``tfar`` in the float64 slab test (dimensionless): covers the
#: rounding of ``t = (X1 - Ox) / Dx``, a few float64 ulps.
SLAB_EPS = 1e-12
#: Relative slack on ``tfar`` and on the culling distance of the float32 node tests
#: (dimensionless): float32 rounding of the moved origin and of the slab ``t``.
SLAB_EPS32 = 4e-6
#: A ray whose float32 node tests (trees) or cell walk (grid) would round by more than this
#: fraction (dimensionless) of the boxes' widening uses float64 tests (far origins).
FAR_FRACTION = 1e-2

# -- BVH (accel/bvh.py) and the shared tree traversal (accel/_tree.py) -----------------------

#: Largest leaf of a BVH, in items. Measured (docs/benchmarks.md): leaves of 2/4/12 no gain.
BVH_LEAF_SIZE = 8
#: SAH bins per node along its longest centroid axis (count); the usual choice, not tuned here.
BVH_BINS = 16
#: Levels whose nodes average fewer items than this (count) use half the SAH bins:
#: measured at 1.3M triangles, 15% less build time for +0.1% node visits per ray.
BVH_SMALL_NODE_ITEMS = 64
#: Nodes of more items than this (count) are binned on a stratified sample of this many:
#: the SAH split of a node of a million items is chosen as well from a thousand of them.
BVH_SAMPLE = 1024
#: Fraction of the items (dimensionless) the BVH's top levels are built on (accel/_bvh_top.py):
#: levels are added while every node keeps BVH_SAMPLE of them.
BVH_TOP_RATE = 0.125
#: Stack pops per traversal step that skip entries culled by the closest hit (count); a
#: ray still on a culled entry rejects it in the next step's box test (same answer;
#: not tuned).
POP_ROUNDS = 2
#: Top levels of a binary tree traversed node-major (accel/_stream.py, count): level by level
#: for all rays at once, one slab test per (ray, node) pair, before each ray's own stack takes
#: over; 0 = off, every ray set goes per ray. Measured (the secondary-ray benchmark, one run, CPU):
#: 4 levels 0.91-1.01x and 8 levels 0.76-0.92x the per-ray speed on rock-330k primary, mirror
#: and diffuse rays, 6 levels 0.8-0.97x on ico-80k: a level costs about what the per-ray steps
#: it replaces cost, plus the hand-over to the stacks, so it is off.
STREAM_LEVELS = 0
#: Finished rays may idle in the per-ray pool (accel/_tree.py) until this fraction of it
#: (dimensionless) is finished: then waiting rays take their slots, or the pool is compacted
#: (refilling or compacting every step cost more than the idle slots' arithmetic; not tuned).
POOL_IDLE_FRACTION = 0.0625
#: Fewest rays (count) of a query for the node-major top levels: below, the per-ray stacks
#: start at the root (a level's fixed NumPy cost is not shared by enough pairs).
STREAM_MIN_RAYS = 4096

#: Rays per packet of the packet traversal (accel/_packets.py, count): 64 is 8x8 pixels of a
#: camera's rays (issue 13: 4x4 packets need 3x the node tests a ray, 16x16 ~24 leaves a packet).
PACKET_SIZE = 64
#: Leaves a packet may meet on average (count) for packets to be used: beyond, each ray would
#: test too many leaves of its packet and the per-ray traversal is faster (measured: 13 leaves
#: per 8x8 packet at 80k triangles and 24-29 a chunk on rock-330k, packets 1.3x faster; 45-56 at
#: 1.3M, 0.6x).
PACKET_LEAF_TARGET = 36
#: Most leaves a packet takes in one round of the packet traversal (count): its steps double
#: from 1 up to this, so packets finding no hit (grazing rays) need few rounds.
PACKET_LEAVES = 16
#: Rays traced together by the packet traversal (count); memory is bounded by this.
PACKET_CHUNK = 65536

# -- grid and octree (accel/grid.py, accel/octree.py) ---------------------------------------

#: Target cells per item of the uniform grid (ratio): resolution ~ (k N)^(1/3) per axis;
#: not tuned (the grid is the lecture's, the BVH the default).
GRID_CELLS_PER_PRIM = 2.0
#: Upper bound of the uniform grid's resolution, in cells per axis (memory bound).
MAX_CELLS_PER_AXIS = 1024
#: Octree subdivision limit, in levels below the root (not tuned).
OCTREE_MAX_DEPTH = 10
#: Octree cells of at most this many items (count) become leaves (as the BVH's, not tuned).
OCTREE_LEAF_SIZE = 8
#: An octree child holding more than this fraction (dimensionless) of its parent's items
#: becomes a leaf: splitting no longer separates them, it only copies them (not tuned).
OCTREE_SPLIT_GAIN = 0.7

# -- mesh kernels (shapes/mesh.py, shapes/triangles.py) -------------------------------------

#: Two crossings of one ray with a mesh closer than this, relative to ``max(1, |t|)``
#: (dimensionless), are one crossing found by two triangles sharing an edge.
EVENT_MERGE = 1e-9
#: Ray-triangle pairs per kernel call (count): a block's gathered records (about 1 MB)
#: stay in the core's L2 cache; whole 262k-pair blocks ran 2-3x slower.
PAIR_BLOCK = 8192

# -- scene files (scenefile/) ----------------------------------------------------------------

#: Largest array a scene file may hold, in elements: refused beyond, before it is loaded.
MAX_ARRAY_ELEMENTS = 200_000_000
