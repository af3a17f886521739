"""Procedural textures as Cycles' SVM evaluates them: Noise, Voronoi, Gradient, White Noise.

Every function follows Cycles' kernel line by line (``intern/cycles/util/hash.h``,
``kernel/svm/noise.h``, ``fractal_noise.h``, ``noisetex.h``, ``voronoi.h``, ``gradient.h``,
``white_noise.h``; Blender 4.2 to 5.3), vectorised over N points: the Jenkins lookup3 hashes on
uint32 arrays, Perlin's gradient noise in 1 to 4 dimensions, the five fractal types of the Noise
node (4.1 merged Musgrave into it: fBm, multifractal, hybrid and ridged multifractal, hetero
terrain; Normalize, Lacunarity, Distortion), and Voronoi's F1, F2 and Smooth F1 with the four
distance metrics. Loops are over octaves and neighbour cells, never over points.

Where Blender versions differ it is a node setting: Voronoi's cells are hashed from their float
position (Jenkins, Blender 4.x; and 1D in 5.x) or from their integer index (PCG, Blender 5.0 on:
``cell_hash``). Cycles computes in float32 and rtcore in float64: values agree to about 1e-6,
except that hashes of a float's bits (White Noise of a continuous input) differ wherever the
input's last bits do; Voronoi's cell corners are integers, exact in both.

The nodes (:class:`NoiseTexture`, :class:`VoronoiTexture`, :class:`GradientTexture`,
:class:`WhiteNoiseTexture`) are value nodes of a material graph (:mod:`rtcore.materials`):
:func:`evaluate` computes one from its inputs. Their Vector, when the Blender node's is
unlinked, is the Texture Coordinate node's Generated output (:class:`TextureCoordinate`), as in
Cycles.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

# -- hashes (util/hash.h) -------------------------------------------------------------------


def _rot(x: NDArray, k: int) -> NDArray:
    return (x << np.uint32(k)) | (x >> np.uint32(32 - k))


def _final(a, b, c):
    """lookup3's ``final`` of uint32 arrays (a new ``(a, b, c)``)."""
    c = (c ^ b) - _rot(b, 14)
    a = (a ^ c) - _rot(c, 11)
    b = (b ^ a) - _rot(a, 25)
    c = (c ^ b) - _rot(b, 16)
    a = (a ^ c) - _rot(c, 4)
    b = (b ^ a) - _rot(a, 14)
    c = (c ^ b) - _rot(b, 24)
    return a, b, c


def _mix(a, b, c):
    """lookup3's ``mix`` of uint32 arrays."""
    a = (a - c) ^ _rot(c, 4)
    c = c + b
    b = (b - a) ^ _rot(a, 6)
    a = a + c
    c = (c - b) ^ _rot(b, 8)
    b = b + a
    a = (a - c) ^ _rot(c, 16)
    c = c + b
    b = (b - a) ^ _rot(a, 19)
    a = a + c
    c = (c - b) ^ _rot(b, 4)
    b = b + a
    return a, b, c


def hash_uint(*keys: NDArray) -> NDArray:
    """(N,) uint32 Cycles' ``hash_uint``, ``hash_uint2``, ``_3`` or ``_4`` of 1 to 4 uint32 keys (N,)."""
    keys = [np.asarray(k, dtype=np.uint32) for k in keys]
    n = len(keys)
    start = np.uint32((0xDEADBEEF + (n << 2) + 13) & 0xFFFFFFFF)
    a = np.full(keys[0].shape, start, dtype=np.uint32)
    b, c = a.copy(), a.copy()
    with np.errstate(over="ignore"):
        if n == 4:
            a, b, c = a + keys[0], b + keys[1], c + keys[2]
            a, b, c = _mix(a, b, c)
            a = a + keys[3]
        else:
            a = a + keys[0]
            if n > 1:
                b = b + keys[1]
            if n > 2:
                c = c + keys[2]
        return _final(a, b, c)[2]


def float_bits(x) -> NDArray:
    """uint32 the bits of ``x`` as a float32 (Cycles' ``__float_as_uint``)."""
    return np.ascontiguousarray(np.asarray(x, dtype=np.float32)).view(np.uint32)


def uint_to_float(h: NDArray) -> NDArray:
    """float64 of Cycles' ``uint_to_float_incl``: ``(float)h / 2^32`` in float32."""
    return (h.astype(np.float32) * np.float32(1.0 / 4294967296.0)).astype(np.float64)


def hash_float(*keys) -> NDArray:
    """(N,) Cycles' ``hash_float_to_float`` .. ``hash_float4_to_float``: 1 to 4 floats (N,) into [0, 1]."""
    return uint_to_float(hash_uint(*(float_bits(k) for k in keys)))


def hash_float_to_vec(p: NDArray, width: int) -> NDArray:
    """(N, width) Cycles' ``hash_floatD_to_float2/3/4`` of points ``p`` (N, D), D = 1 to 4 (the
    components' order and seeds as ``util/hash.h`` writes them)."""
    c = [p[:, i] for i in range(p.shape[1])]
    one, two = np.ones(len(p)), np.full(len(p), 2.0)
    d = len(c)
    if d == 1:
        table = {2: [c, c + [one]], 3: [c, c + [one], c + [two]]}
    elif d == 2:
        table = {2: [c, c + [one]], 3: [c, c + [one], c + [two]]}
    elif d == 3:
        x, y, z = c
        table = {2: [[x, y, z], [z, x, y]], 3: [c, c + [one], c + [two]]}
    else:
        x, y, z, w = c
        table = {2: [[x, y, z, w], [z, x, w, y]], 3: [[x, y, z, w], [z, x, w, y], [w, z, y, x]],
                 4: [[x, y, z, w], [w, x, y, z], [z, w, x, y], [y, z, w, x]]}
    return np.stack([hash_float(*keys) for keys in table[width]], axis=1)


def hash_pcg(k: NDArray) -> NDArray:
    """(N, D) int32 Cycles' ``hash_pcg2d_i`` / ``3d`` / ``4d`` of integer cells ``k`` (N, D), D = 2 to 4
    (Blender 5's signed variant: wrapping int32 arithmetic, the result masked to 31 bits)."""
    v = [np.asarray(k[:, i], dtype=np.int32) for i in range(k.shape[1])]
    d = len(v)
    with np.errstate(over="ignore"):
        v = [x * np.int32(1664525) + np.int32(1013904223) for x in v]
        for _ in range(2):
            if d == 2:
                v[0] = v[0] + v[1] * np.int32(1664525)
                v[1] = v[1] + v[0] * np.int32(1664525)
            elif d == 3:
                v[0] = v[0] + v[1] * v[2]
                v[1] = v[1] + v[2] * v[0]
                v[2] = v[2] + v[0] * v[1]
            else:
                v[0] = v[0] + v[1] * v[3]
                v[1] = v[1] + v[2] * v[0]
                v[2] = v[2] + v[0] * v[1]
                v[3] = v[3] + v[1] * v[2]
            if _ == 0:
                v = [x ^ (x >> np.int32(16)) for x in v]
    return np.stack(v, axis=1) & np.int32(0x7FFFFFFF)


def hash_int_to_vec(k: NDArray, width: int) -> NDArray:
    """(N, width) Cycles' ``hash_int2/3/4_to_float2/3/4`` of integer cells ``k`` (N, D) (Blender 5):
    a 2D cell's colour hashes ``(x, y, 0)``, a 4D cell's is the first three of its four."""
    if k.shape[1] == 2 and width == 3:
        k = np.concatenate((k, np.zeros((len(k), 1), dtype=k.dtype)), axis=1)
    h = hash_pcg(k)
    f = h.astype(np.float32) * np.float32(1.0 / 2147483648.0)
    return f[:, :width].astype(np.float64)


# -- Perlin noise (kernel/svm/noise.h) ------------------------------------------------------

#: Cycles' ``noise_scale1`` .. ``noise_scale4``: each dimension's Perlin noise scaled to about [-1, 1]
NOISE_SCALE = {1: 0.2500, 2: 0.6616, 3: 0.9820, 4: 0.8344}


def _fade(t: NDArray) -> NDArray:
    return t * t * t * (t * (t * 6.0 - 15.0) + 10.0)


def _negate_if(value: NDArray, condition: NDArray) -> NDArray:
    return np.where(condition != 0, -value, value)


def _grad(h: NDArray, f: list) -> NDArray:
    """Cycles' ``grad1`` .. ``grad4``: the corner's gradient (chosen by its hash ``h``) dotted with the
    offsets ``f`` from the corner (a list of D arrays)."""
    h = h.astype(np.int64)
    if len(f) == 1:
        h = h & 15
        return _negate_if(1.0 + (h & 7), h & 8) * f[0]
    if len(f) == 2:
        x, y = f
        h = h & 7
        u, v = np.where(h < 4, x, y), 2.0 * np.where(h < 4, y, x)
        return _negate_if(u, h & 1) + _negate_if(v, h & 2)
    if len(f) == 3:
        x, y, z = f
        h = h & 15
        u = np.where(h < 8, x, y)
        v = np.where(h < 4, y, np.where((h == 12) | (h == 14), x, z))
        return _negate_if(u, h & 1) + _negate_if(v, h & 2)
    x, y, z, w = f
    h = h & 31
    u, v, s = np.where(h < 24, x, y), np.where(h < 16, y, z), np.where(h < 8, z, w)
    return _negate_if(u, h & 1) + _negate_if(v, h & 2) + _negate_if(s, h & 4)


def perlin(p: NDArray) -> NDArray:
    """(N,) Cycles' ``perlin_1d`` .. ``perlin_4d`` at points ``p`` (N, D): gradients at the 2^D corners
    of each point's cell (hashed from the corners' integer coordinates), blended by the quintic fade."""
    cell = np.floor(p)
    frac = p - cell
    corner = cell.astype(np.int64).astype(np.uint32)
    d = p.shape[1]
    fade = _fade(frac)
    values = []
    # The 2^D corners, bit i of the corner's number its offset along axis i (Cycles' order)
    for bits in range(1 << d):
        offset = [(bits >> i) & 1 for i in range(d)]
        with np.errstate(over="ignore"):
            h = hash_uint(*(corner[:, i] + np.uint32(offset[i]) for i in range(d)))
        values.append(_grad(h, [frac[:, i] - offset[i] for i in range(d)]))
    # Blend along x, then y, z, w
    for i in range(d):
        t = fade[:, i]
        values = [(1.0 - t) * values[k] + t * values[k + 1] for k in range(0, len(values), 2)]
    return values[0]


def snoise(p: NDArray) -> NDArray:
    """(N,) Cycles' signed noise ``snoise_Nd`` of points ``p`` (N, D): Perlin noise repeated every 100000
    (a half-cell shift beyond 1e6), scaled by :data:`NOISE_SCALE`."""
    correction = 0.5 * (np.abs(p) >= 1000000.0)
    return NOISE_SCALE[p.shape[1]] * perlin(np.fmod(p, 100000.0) + correction)


# -- the Noise node's fractals (kernel/svm/fractal_noise.h) ---------------------------------

#: The Noise Texture's types (Blender's ``noise_type``, 4.1 on; before: fBm)
NOISE_TYPES = ("FBM", "MULTIFRACTAL", "HYBRID_MULTIFRACTAL", "RIDGED_MULTIFRACTAL", "HETERO_TERRAIN")


def _octaves(detail: NDArray) -> int:
    """How many whole octaves the loop of any point runs (``float_to_int(detail)`` + 1, the most)."""
    return int(np.max(detail.astype(np.int64), initial=0)) + 1


def fractal(kind: str, p: NDArray, detail, roughness, lacunarity, offset, gain, normalize: bool) -> NDArray:
    """(N,) Cycles' ``noise_select``: the fractal ``kind`` (:data:`NOISE_TYPES`) of points ``p`` (N, D);
    the other arguments (N,) per point (``detail`` in [0, 15])."""
    whole = detail.astype(np.int64)  # float_to_int: towards zero (detail >= 0)
    rmd = detail - np.floor(detail)
    lac = lacunarity[:, None]
    n = len(p)
    if kind == "FBM":
        fscale, amp, maxamp, total = np.ones(n), np.ones(n), np.zeros(n), np.zeros(n)
        for i in range(_octaves(detail)):
            on = i <= whole
            t = snoise(fscale[:, None] * p)
            total, maxamp = np.where(on, total + t * amp, total), np.where(on, maxamp + amp, maxamp)
            amp, fscale = np.where(on, amp * roughness, amp), np.where(on, fscale * lacunarity, fscale)
        t = snoise(fscale[:, None] * p)
        total2 = total + t * amp
        with np.errstate(divide="ignore", invalid="ignore"):
            if normalize:
                last = 0.5 * total / maxamp + 0.5
                more = last + rmd * (0.5 * total2 / (maxamp + amp) + 0.5 - last)
            else:
                last, more = total, total + rmd * (total2 - total)
        return np.where(rmd != 0.0, more, last)
    if kind == "MULTIFRACTAL":
        value, pwr = np.ones(n), np.ones(n)
        for i in range(_octaves(detail)):
            on = i <= whole
            value = np.where(on, value * (pwr * snoise(p) + 1.0), value)
            pwr, p = np.where(on, pwr * roughness, pwr), np.where(on[:, None], p * lac, p)
        return np.where(rmd != 0.0, value * (rmd * pwr * snoise(p) + 1.0), value)
    if kind == "HETERO_TERRAIN":
        pwr = roughness.copy()
        value = offset + snoise(p)
        p = p * lac
        for i in range(1, _octaves(detail)):
            on = i <= whole
            value = np.where(on, value + (snoise(p) + offset) * pwr * value, value)
            pwr, p = np.where(on, pwr * roughness, pwr), np.where(on[:, None], p * lac, p)
        return np.where(rmd != 0.0, value + rmd * ((snoise(p) + offset) * pwr * value), value)
    if kind == "HYBRID_MULTIFRACTAL":
        pwr, value, weight = np.ones(n), np.zeros(n), np.ones(n)
        running = np.ones(n, bool)
        for i in range(_octaves(detail)):
            running &= (weight > 0.001) & (i <= whole)
            weight = np.where(running, np.minimum(weight, 1.0), weight)
            signal = (snoise(p) + offset) * pwr
            pwr = np.where(running, pwr * roughness, pwr)
            value = np.where(running, value + weight * signal, value)
            weight = np.where(running, weight * gain * signal, weight)
            p = np.where(running[:, None], p * lac, p)
        last = (rmd != 0.0) & (weight > 0.001)
        weight = np.minimum(weight, 1.0)
        return np.where(last, value + rmd * weight * ((snoise(p) + offset) * pwr), value)
    if kind == "RIDGED_MULTIFRACTAL":
        pwr = roughness.copy()
        signal = offset - np.abs(snoise(p))
        signal = signal * signal
        value, weight = signal.copy(), np.ones(n)
        for i in range(1, _octaves(detail)):
            on = i <= whole
            p = np.where(on[:, None], p * lac, p)
            weight = np.where(on, np.clip(signal * gain, 0.0, 1.0), weight)
            new = offset - np.abs(snoise(p))
            signal = np.where(on, new * new * weight, signal)
            value = np.where(on, value + signal * pwr, value)
            pwr = np.where(on, pwr * roughness, pwr)
        return value
    raise ValueError(f"Noise Texture: type {kind!r} is not computed (expected one of {', '.join(NOISE_TYPES)})")


def random_offsets(seed: float, d: int) -> NDArray:
    """(D,) Cycles' ``random_float_offset`` / ``random_floatD_offset``: a fixed shift in [100, 200] per
    axis, the seed of the Noise node's distortion and colour channels (float32 as Cycles)."""
    if d == 1:
        h = hash_float(np.array([seed]))
    else:
        h = np.array([hash_float(np.array([seed]), np.array([float(k)]))[0] for k in range(d)])
    return (np.float32(100.0) + h.astype(np.float32) * np.float32(100.0)).astype(np.float64).reshape(d)


def noise_texture(p: NDArray, detail, roughness, lacunarity, offset, gain, distortion, kind: str = "FBM",
                  normalize: bool = True, color: bool = True) -> tuple[NDArray, NDArray | None]:
    """Cycles' ``noise_texture_Nd`` at scaled points ``p`` (N, D), D = 1 to 4: ``(value (N,), colour (N, 3)
    or None)``; ``distortion`` shifts each axis by noise of the point seeded 0 .. D−1, the colour's
    green and blue are the fractal at the point shifted by seeds D and D + 1 (``D == 1``: 1 and 2)."""
    d = p.shape[1]
    distortion = np.asarray(distortion, dtype=np.float64)
    if np.any(distortion != 0.0):
        shift = np.stack([snoise(p + random_offsets(float(k), d)) for k in range(d)], axis=1)
        p = p + np.where((distortion != 0.0)[:, None], shift * distortion[:, None], 0.0)
    args = (detail, roughness, lacunarity, offset, gain, normalize)
    value = fractal(kind, p, *args)
    if not color:
        return value, None
    first = 1 if d == 1 else d
    channels = [fractal(kind, p + random_offsets(float(first + k), d), *args) for k in range(2)]
    return value, np.stack([value] + channels, axis=1)


# -- Voronoi (kernel/svm/voronoi.h) -----------------------------------------------------------

#: Voronoi features rtcore computes (Blender's ``feature``)
VORONOI_FEATURES = ("F1", "F2", "SMOOTH_F1")
#: Voronoi distance metrics (Blender's ``distance``)
VORONOI_METRICS = ("EUCLIDEAN", "MANHATTAN", "CHEBYCHEV", "MINKOWSKI")
#: How a Voronoi cell's point and colour are hashed: from its float position (Jenkins, Blender 4.x,
#: and 1D always) or from its integer index (PCG, Blender 5.0 on, 2D to 4D)
CELL_HASHES = ("JENKINS_FLOAT", "PCG_INT")


def voronoi_distance(a: NDArray, b: NDArray, metric: str, exponent: NDArray, bound: bool = False) -> NDArray:
    """(..., ) Cycles' ``voronoi_distance`` (``bound``: ``voronoi_distance_bound``, the cheaper form that
    orders distances the same) between points ``a`` and ``b`` (..., D); ``exponent`` broadcast to (...)."""
    diff = np.abs(a - b)
    if metric == "EUCLIDEAN":
        squared = np.sum(diff * diff, axis=-1)
        return squared if bound else np.sqrt(squared)
    if metric == "MANHATTAN":
        return np.sum(diff, axis=-1)
    if metric == "CHEBYCHEV":
        return np.max(diff, axis=-1)
    if metric == "MINKOWSKI":
        with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
            total = np.sum(np.power(diff, exponent[..., None]), axis=-1)
            return total if bound else np.power(total, 1.0 / exponent)
    raise ValueError(f"Voronoi: metric {metric!r} is not computed (expected one of {', '.join(VORONOI_METRICS)})")


def _cell_jitter(cells: NDArray, cell_hash: str) -> NDArray:
    """Each cell's point offset (M, D) in [0, 1], of cells (M, D) (whole numbers)."""
    d = cells.shape[1]
    if cell_hash == "PCG_INT" and d > 1:
        return hash_int_to_vec(cells.astype(np.int64).astype(np.int32), d)
    if d == 1:
        return hash_float(cells[:, 0])[:, None]
    return hash_float_to_vec(cells, d)


def _cell_color(cells: NDArray, cell_hash: str) -> NDArray:
    """Each cell's colour (M, 3), of cells (M, D) (whole numbers)."""
    if cell_hash == "PCG_INT" and cells.shape[1] > 1:
        return hash_int_to_vec(cells.astype(np.int64).astype(np.int32), 3)
    return hash_float_to_vec(cells, 3)


def _neighbours(d: int, reach: int) -> NDArray:
    """(K, D) the cell offsets Cycles' loops visit, in its order (x fastest), from −reach to reach."""
    axes = np.arange(-reach, reach + 1)
    grid = np.stack(np.meshgrid(*([axes] * d), indexing="ij"), axis=-1).reshape(-1, d)
    return grid[:, ::-1].astype(np.float64)  # the last axis (x) varies fastest


def voronoi_octave(coord: NDArray, feature: str, metric: str, exponent: NDArray, randomness: NDArray,
                   smoothness: NDArray, cell_hash: str) -> tuple[NDArray, NDArray, NDArray]:
    """One octave, Cycles' ``voronoi_f1`` / ``voronoi_f2`` / ``voronoi_smooth_f1`` at points ``coord``
    (N, D): ``(distance (N,), colour (N, 3), position (N, D))``; ``smoothness`` already halved and clamped."""
    n, d = coord.shape
    cell = np.floor(coord)
    local = coord - cell
    smooth = feature == "SMOOTH_F1"
    offsets = _neighbours(d, 2 if smooth else 1)
    k = len(offsets)
    cells = (cell[:, None, :] + offsets[None]).reshape(-1, d)
    points = offsets[None] + _cell_jitter(cells, cell_hash).reshape(n, k, d) * randomness[:, None, None]
    if smooth:
        return _smooth_f1(points, _cell_color(cells, cell_hash).reshape(n, k, 3), local, cell, metric, exponent,
                          smoothness)
    ranking = voronoi_distance(points, local[:, None, :], metric, exponent[:, None], bound=True)
    if feature == "F1":
        pick = np.argmin(ranking, axis=1)  # the first of equals, as Cycles' strict <
    else:
        pick = np.argsort(ranking, axis=1, kind="stable")[:, 1]
    rows = np.arange(n)
    target = points[rows, pick]
    distance = voronoi_distance(target, local, metric, exponent)
    return distance, _cell_color(cell + offsets[pick], cell_hash), target + cell


def _smooth_f1(points, colors, local, cell, metric, exponent, smoothness):
    """Cycles' ``voronoi_smooth_f1``: the cells' distances, colours and points blended in its loop order."""
    n = len(local)
    distance, color, position = np.zeros(n), np.zeros((n, 3)), np.zeros(local.shape)
    with np.errstate(divide="ignore", invalid="ignore"):
        for j in range(points.shape[1]):
            to_point = voronoi_distance(points[:, j], local, metric, exponent)
            if j == 0:
                h = np.ones(n)
            else:
                x = 0.5 + 0.5 * (distance - to_point) / smoothness
                t = np.clip(x, 0.0, 1.0)
                h = np.where(x < 0.0, 0.0, np.where(x >= 1.0, 1.0, (3.0 - 2.0 * t) * (t * t)))
            correction = smoothness * h * (1.0 - h)
            distance = distance + h * (to_point - distance) - correction
            correction = correction / (1.0 + 3.0 * smoothness)
            color = color + h[:, None] * (colors[:, j] - color) - correction[:, None]
            position = position + h[:, None] * (points[:, j] - position) - correction[:, None]
    return distance, color, cell + position


def voronoi_texture(coord: NDArray, scale, detail, roughness, lacunarity, smoothness, exponent, randomness,
                    feature: str = "F1", metric: str = "EUCLIDEAN", normalize: bool = False,
                    cell_hash: str = "JENKINS_FLOAT") -> tuple[NDArray, NDArray, NDArray]:
    """Cycles' ``svm_node_tex_voronoi`` (its ``fractal_voronoi_x_fx``) of points ``coord`` (N, D), before
    scaling; the other inputs (N,). Returns ``(distance (N,), colour (N, 3), position (N, D))`` (the
    position divided back by ``scale``)."""
    if feature not in VORONOI_FEATURES:
        raise ValueError(f"Voronoi: feature {feature!r} is not computed (expected one of {', '.join(VORONOI_FEATURES)})")
    n, d = coord.shape
    detail, roughness = np.clip(detail, 0.0, 15.0), np.clip(roughness, 0.0, 1.0)
    randomness = np.clip(randomness, 0.0, 1.0)
    smoothness = np.clip(smoothness / 2.0, 0.0, 0.5)
    coord = coord * scale[:, None]
    # The largest distance an octave gives (its Normalize divides by it)
    half = np.repeat((0.5 + 0.5 * randomness)[:, None], d, axis=1)
    max_distance = (voronoi_distance(np.zeros_like(half), half, metric, exponent) if d > 1 else half[:, 0])
    max_distance = max_distance * (2.0 if feature == "F2" else 1.0)
    use_smooth = feature == "SMOOTH_F1"
    amplitude, max_amp, octave_scale = np.ones(n), np.zeros(n), np.ones(n)
    distance, color, position = np.zeros(n), np.zeros((n, 3)), np.zeros((n, d))
    zero_input = (detail == 0.0) | (roughness == 0.0)
    last = np.ceil(detail)
    for i in range(int(np.max(last, initial=0.0)) + 1):
        on = i <= last
        if use_smooth:  # a smoothness of 0 is F1
            parts = [voronoi_octave(coord * octave_scale[:, None], f, metric, exponent, randomness, smoothness,
                                    cell_hash) for f in ("SMOOTH_F1", "F1")]
            flat = smoothness == 0.0
            o_dist, o_col, o_pos = (np.where(flat if a.ndim == 1 else flat[:, None], b, a)
                                    for a, b in zip(*parts))
        else:
            o_dist, o_col, o_pos = voronoi_octave(coord * octave_scale[:, None], feature, metric, exponent,
                                                  randomness, smoothness, cell_hash)
        first = on & zero_input & (i == 0)
        whole = on & ~zero_input & (i <= detail)
        part = on & ~zero_input & (i > detail) & (detail - np.floor(detail) != 0.0)
        rmd = detail - np.floor(detail)
        scaled = o_pos / octave_scale[:, None]
        # The first octave alone (detail or roughness 0)
        distance, color, position = (np.where(first, o_dist, distance), np.where(first[:, None], o_col, color),
                                     np.where(first[:, None], o_pos, position))
        max_amp = np.where(first, 1.0, max_amp)
        # The remainder of a fractional detail: the next octave lerped in
        mixed = position + amplitude[:, None] * (scaled - position)
        max_amp = np.where(part, max_amp + rmd * amplitude, max_amp)
        distance = np.where(part, distance + rmd * o_dist * amplitude, distance)
        color = np.where(part[:, None], color + rmd[:, None] * o_col * amplitude[:, None], color)
        position = np.where(part[:, None], position + rmd[:, None] * (mixed - position), position)
        # A whole octave
        max_amp = np.where(whole, max_amp + amplitude, max_amp)
        distance = np.where(whole, distance + o_dist * amplitude, distance)
        color = np.where(whole[:, None], color + o_col * amplitude[:, None], color)
        position = np.where(whole[:, None], mixed, position)
        octave_scale = np.where(whole, octave_scale * lacunarity, octave_scale)
        amplitude = np.where(whole, amplitude * roughness, amplitude)
    if normalize:
        with np.errstate(divide="ignore", invalid="ignore"):
            distance = distance / (max_amp * max_distance)
            color = color / max_amp[:, None]
    with np.errstate(divide="ignore", invalid="ignore"):
        position = np.where(scale[:, None] != 0.0, position / np.where(scale != 0.0, scale, 1.0)[:, None], 0.0)
    return distance, color, position


# -- Gradient and White Noise ---------------------------------------------------------------

#: The Gradient Texture's types (Blender's ``gradient_type``)
GRADIENTS = ("LINEAR", "QUADRATIC", "EASING", "DIAGONAL", "RADIAL", "QUADRATIC_SPHERE", "SPHERICAL")


def gradient(p: NDArray, kind: str) -> NDArray:
    """(N,) Cycles' ``svm_gradient`` of points ``p`` (N, 3), clamped to [0, 1] as the node stores it."""
    x, y, z = p[:, 0], p[:, 1], p[:, 2]
    if kind == "LINEAR":
        f = x
    elif kind == "QUADRATIC":
        f = np.maximum(x, 0.0) ** 2
    elif kind == "EASING":
        r = np.clip(x, 0.0, 1.0)
        t = r * r
        f = 3.0 * t - 2.0 * t * r
    elif kind == "DIAGONAL":
        f = (x + y) * 0.5
    elif kind == "RADIAL":
        f = np.arctan2(y, x) / (2.0 * np.pi) + 0.5
    elif kind in ("QUADRATIC_SPHERE", "SPHERICAL"):
        r = np.maximum(0.999999 - np.sqrt(x * x + y * y + z * z), 0.0)
        f = r * r if kind == "QUADRATIC_SPHERE" else r
    else:
        raise ValueError(f"Gradient Texture: type {kind!r} is not computed (expected one of {', '.join(GRADIENTS)})")
    return np.clip(f, 0.0, 1.0)


def white_noise(p: NDArray) -> tuple[NDArray, NDArray]:
    """Cycles' White Noise of points ``p`` (N, D), D = 1 to 4 (their float32 bits hashed): ``(value (N,),
    colour (N, 3))``."""
    return hash_float(*(p[:, i] for i in range(p.shape[1]))), hash_float_to_vec(p, 3)


# -- Magic and Wave (kernel/svm/magic.h, wave.h) --------------------------------------------


def magic(p: NDArray, scale: NDArray, depth: int, distortion: NDArray, scale_first: bool = False) -> NDArray:
    """(N, 3) Cycles' ``svm_magic`` of points ``p`` (N, 3): ``depth`` (0 to 10) rounds of sines and
    cosines. ``scale_first``: the point is scaled before it is wrapped into [0, 2π) (Cycles of Blender
    5.3; before, 4.x and 5.0, the wrapped point is scaled inside the sines)."""
    s = scale[:, None]
    q = np.fmod(p * s, 2.0 * np.pi) if scale_first else np.fmod(p, 2.0 * np.pi)
    k = 5.0 if scale_first else 5.0 * scale
    px, py, pz = q[:, 0], q[:, 1], q[:, 2]
    x, y, z = np.sin((px + py + pz) * k), np.cos((-px + py - pz) * k), -np.cos((-px - py + pz) * k)
    d = distortion
    if depth > 0:
        x, y, z = x * d, y * d, z * d
        y = -np.cos(x - y + z) * d
        # The deeper rounds, each one component's new value (Cycles' nested ifs, n > 1 .. n > 9)
        rounds = [("x", lambda: np.cos(x - y - z)), ("z", lambda: np.sin(-x - y - z)),
                  ("x", lambda: -np.cos(-x + y - z)), ("y", lambda: -np.sin(-x + y + z)),
                  ("y", lambda: -np.cos(-x + y + z)), ("x", lambda: np.cos(x + y + z)),
                  ("z", lambda: np.sin(x + y - z)), ("x", lambda: -np.cos(-x - y + z)),
                  ("y", lambda: -np.sin(x - y + z))]
        for axis, value in rounds[:max(depth - 1, 0)]:
            new = value() * d
            x, y, z = (new, y, z) if axis == "x" else (x, new, z) if axis == "y" else (x, y, new)
    with np.errstate(divide="ignore", invalid="ignore"):
        twice = np.where(d != 0.0, 2.0 * d, 1.0)
        x, y, z = x / twice, y / twice, z / twice
    return np.stack([0.5 - x, 0.5 - y, 0.5 - z], axis=1)


#: The Wave Texture's settings (Blender's names)
WAVE_TYPES, WAVE_PROFILES = ("BANDS", "RINGS"), ("SIN", "SAW", "TRI")
BANDS_DIRECTIONS, RINGS_DIRECTIONS = ("X", "Y", "Z", "DIAGONAL"), ("X", "Y", "Z", "SPHERICAL")


def wave(p: NDArray, kind: str, direction: str, profile: str, distortion, detail, detail_scale, detail_roughness,
         phase) -> NDArray:
    """(N,) Cycles' ``svm_wave`` of scaled points ``p`` (N, 3): bands along an axis (or the diagonal)
    or rings about one (or spherical), shifted by ``phase`` and by ``distortion`` times an fBm noise
    of the point (normalised, lacunarity 2), through a sine, saw or triangle profile."""
    p = (p + 0.000001) * 0.999999
    if kind == "BANDS":
        n = {"X": lambda: p[:, 0] * 20.0, "Y": lambda: p[:, 1] * 20.0, "Z": lambda: p[:, 2] * 20.0,
             "DIAGONAL": lambda: p.sum(axis=1) * 10.0}[direction]()
    else:
        keep = {"X": (0.0, 1.0, 1.0), "Y": (1.0, 0.0, 1.0), "Z": (1.0, 1.0, 0.0), "SPHERICAL": (1.0, 1.0, 1.0)}
        n = np.linalg.norm(p * np.array(keep[direction]), axis=1) * 20.0
    n = n + phase
    if np.any(distortion != 0.0):
        noise = fractal("FBM", p * detail_scale[:, None], np.clip(detail, 0.0, 15.0), detail_roughness,
                        np.full(len(p), 2.0), np.zeros(len(p)), np.ones(len(p)), True)
        n = n + np.where(distortion != 0.0, distortion * (noise * 2.0 - 1.0), 0.0)
    if profile == "SIN":
        return 0.5 + 0.5 * np.sin(n - np.pi / 2.0)
    n = n / (2.0 * np.pi)
    if profile == "SAW":
        return n - np.floor(n)
    return np.abs(n - np.floor(n + 0.5)) * 2.0


# -- Brick (kernel/svm/brick.h) --------------------------------------------------------------


def brick_noise(n: NDArray) -> NDArray:
    """(N,) Cycles' ``brick_noise``: its fast integer noise of uint32 ``n`` (N,), in [0, 1)."""
    with np.errstate(over="ignore"):
        n = (np.asarray(n, dtype=np.uint32) + np.uint32(1013)) & np.uint32(0x7FFFFFFF)
        n = (n >> np.uint32(13)) ^ n
        nn = (n * (n * n * np.uint32(60493) + np.uint32(19990303)) + np.uint32(1376312589)) & np.uint32(0x7FFFFFFF)
    return 0.5 * (nn.astype(np.float32) / np.float32(1073741824.0)).astype(np.float64)


def brick(p: NDArray, mortar_size, mortar_smooth, bias, brick_width, row_height, offset_amount: float,
          offset_frequency: int, squash_amount: float, squash_frequency: int) -> tuple[NDArray, NDArray]:
    """Cycles' ``svm_brick`` of scaled points ``p`` (N, 3): ``(tint (N,), mortar (N,))``, rows of bricks
    offset every ``offset_frequency`` rows and squashed every ``squash_frequency``."""
    row = np.floor(p[:, 1] / row_height).astype(np.int64)
    width = np.asarray(brick_width, dtype=np.float64) * np.ones(len(p))
    offset = np.zeros(len(p))
    if offset_frequency and squash_frequency:
        width = np.where(np.fmod(row, squash_frequency) != 0, width, width * squash_amount)  # C's % truncates
        offset = np.where(np.fmod(row, offset_frequency) != 0, 0.0, width * offset_amount)
    number = np.floor((p[:, 0] + offset) / width).astype(np.int64)
    x = (p[:, 0] + offset) - width * number
    y = p[:, 1] - row_height * row
    key = ((row.astype(np.int64) << 16) + (number & 0xFFFF)) & 0xFFFFFFFF
    tint = np.clip(brick_noise(key.astype(np.uint32)) + bias, 0.0, 1.0)
    distance = np.minimum(np.minimum(x, y), np.minimum(width - x, row_height - y))
    with np.errstate(divide="ignore", invalid="ignore"):
        f = (1.0 - distance / mortar_size) / mortar_smooth
    smooth = np.where(f <= 0.0, 0.0, np.where(f >= 1.0, 1.0, 3.0 * f * f - 2.0 * f * f * f))
    mortar = np.where(distance >= mortar_size, 0.0, np.where(mortar_smooth == 0.0, 1.0, smooth))
    return tint, mortar


# -- texture coordinates -------------------------------------------------------------------


def auto_texspace(vertices: NDArray) -> tuple[NDArray, NDArray]:
    """Blender's automatic texture space of ``vertices`` (V, 3): ``(location, size)``, the centre and
    half-extent of their box, a flat axis's size 1 and a tiny one's 1e-5 (``BKE_mesh_texspace_calc``)."""
    if len(vertices) == 0:
        lo, hi = -np.ones(3), np.ones(3)
    else:
        lo, hi = vertices.min(axis=0), vertices.max(axis=0)
    location, size = (lo + hi) / 2.0, (hi - lo) / 2.0
    size = np.where(size == 0.0, 1.0, np.where((size > 0.0) & (size < 0.00001), 0.00001, size))
    return location, size


def generated(local: NDArray, texspace) -> NDArray:
    """(N, 3) the Generated coordinates of object-space points ``local`` (N, 3) in a texture space
    ``(location, size)``: ``(P − location) / (2 size) + 0.5`` (Cycles' ``mesh_texture_space``; a size
    of 0 maps to 0 on that axis)."""
    location, size = (np.asarray(x, dtype=np.float64) for x in texspace)
    inverse = np.where(size != 0.0, 0.5 / np.where(size != 0.0, size, 1.0), 0.0)
    return local * inverse - (location * inverse - 0.5)


# -- the nodes ------------------------------------------------------------------------------

#: Texture Coordinate outputs rtcore reads (:class:`TextureCoordinate`), and the Geometry node's Position
COORDINATES = ("Generated", "Object", "Normal", "Position", "Camera", "Window", "Reflection", "Tangent")


@dataclass(frozen=True)
class TextureCoordinate:
    """A Texture Coordinate node's ``Generated`` (the mesh's texture space, [0, 1] over its box),
    ``Object`` (the hit in object space, or in the space of the node's ``object``:
    ``object_from_world`` its 4×4 inverse matrix as nested tuples), ``Normal`` (the shading normal in
    object space), ``Camera`` (the hit in the render camera's space: ``object_from_world`` Cycles'
    ``worldtocamera``, x right, y up, z forward), ``Window`` (where the hit projects on the camera's
    frame, [0, 1] from its bottom-left corner, z 0: ``object_from_world`` as for Camera and
    ``window`` ``(orthographic, Wp, Hp, shift_x, shift_y)`` the camera's plane at distance 1,
    :func:`window`) or ``Reflection`` (the view direction mirrored about the shading normal, world
    space) output; and the Geometry node's ``Position`` (the hit in world space) and ``Tangent`` (Cycles'
    ``primitive_tangent``: about the object's z axis, from the Generated coordinates, :func:`radial_tangent`)."""

    output: str = "Generated"
    object_from_world: tuple | None = None
    window: tuple | None = None


def radial_tangent(generated: NDArray, normal: NDArray, world_from_object: NDArray) -> NDArray:
    """(N, 3) Cycles' ``primitive_tangent`` of a mesh hit: ``(−(y − ½), x − ½, 0)`` of its Generated
    coordinates (N, 3) turned to world space as a normal (``object_normal_transform`` of
    ``world_from_object``, (4, 4) or per hit (N, 4, 4)), then made perpendicular to the shading
    ``normal`` (N, 3): ``N × normalize(t × N)``."""
    t = np.stack((-(generated[:, 1] - 0.5), generated[:, 0] - 0.5, np.zeros(len(generated))), axis=1)
    inverse = np.linalg.inv(np.asarray(world_from_object, dtype=np.float64)[..., :3, :3])  # (4, 4) or per hit (N, 4, 4)
    t = t @ inverse if inverse.ndim == 2 else np.einsum("ni,nij->nj", t, inverse)  # (the inverse transposed, on rows)
    t = t / np.maximum(np.linalg.norm(t, axis=1, keepdims=True), 1e-300)
    side = np.cross(t, normal)
    side = side / np.maximum(np.linalg.norm(side, axis=1, keepdims=True), 1e-300)
    return np.cross(normal, side)


#: The Vector Transform node's types and spaces (Blender's ``vector_type``, ``convert_from``/``convert_to``)
TRANSFORM_TYPES = ("POINT", "VECTOR", "NORMAL")
TRANSFORM_SPACES = ("WORLD", "OBJECT", "CAMERA")


@dataclass(frozen=True)
class VectorTransform:
    """Vector Transform node: ``vector`` as a ``kind`` of :data:`TRANSFORM_TYPES` from space
    ``convert_from`` to ``convert_to`` (:data:`TRANSFORM_SPACES`), the hit object's matrix and the
    render camera's ``camera_from_world`` (:func:`camera_view`'s; None: no camera, the camera space is
    the world's) (:func:`vector_transform`)."""

    vector: object
    kind: str = "VECTOR"
    convert_from: str = "WORLD"
    convert_to: str = "OBJECT"
    camera_from_world: tuple | None = None


def _apply(A: NDArray, v: NDArray) -> NDArray:
    """(N, 3) the 3×3 matrix ``A`` (or one per row, (N, 3, 3)) times the rows of ``v``."""
    return v @ A.T if A.ndim == 2 else np.einsum("nij,nj->ni", A, v)


def _unit(v: NDArray) -> NDArray:
    length = np.linalg.norm(v, axis=1, keepdims=True)
    return np.where(length > 0, v / np.where(length > 0, length, 1.0), 0.0)


def vector_transform(node: VectorTransform, v: NDArray, world_from_object: NDArray) -> NDArray:
    """(N, 3) Cycles' ``svm_node_vector_transform`` of vectors ``v`` (N, 3) at hits of an object of
    ``world_from_object`` (4, 4) or (N, 4, 4): points with the translation, vectors without,
    normals by the inverse transpose and normalised (a normal into or out of camera space too)."""
    M = np.asarray(world_from_object, dtype=np.float64)
    M3, t = M[..., :3, :3], M[..., :3, 3]
    T = np.eye(4) if node.camera_from_world is None else np.asarray(node.camera_from_world, dtype=np.float64)
    C3, c = T[:3, :3], T[:3, 3]
    kind, frm, to = node.kind, node.convert_from, node.convert_to

    def to_object(x):  # object_inverse_{position,dir,normal}_transform
        if kind == "NORMAL":
            return _unit(_apply(np.swapaxes(M3, -1, -2), x))
        inverse = np.linalg.inv(M3)
        return _apply(inverse, x - t if kind == "POINT" else x)

    def from_object(x):  # object_{position,dir,normal}_transform
        if kind == "NORMAL":
            return _unit(_apply(np.swapaxes(np.linalg.inv(M3), -1, -2), x))
        return _apply(M3, x) + (t if kind == "POINT" else 0.0)

    def to_camera(x):  # worldtocamera (a normal: by cameratoworld's transpose, normalised)
        y = x @ C3.T + (c if kind == "POINT" else 0.0)
        return _unit(y) if kind == "NORMAL" else y

    def from_camera(x):
        y = (x - (c if kind == "POINT" else 0.0)) @ C3
        return _unit(y) if kind == "NORMAL" else y

    if frm == to:
        return v
    if frm == "WORLD":
        return to_camera(v) if to == "CAMERA" else to_object(v)
    if frm == "CAMERA":
        world = from_camera(v)
        return world if to == "WORLD" else to_object(world)
    world = from_object(v)
    return world if to == "WORLD" else to_camera(world)


def camera_view(camera) -> tuple | None:
    """``(camera_from_world, window)`` of a :class:`rtcore.camera.Camera` for :class:`TextureCoordinate`'s
    Camera and Window: Cycles' ``worldtocamera`` (rows Right, Up, Dir and the translation; 4×4 nested
    tuples) and ``(orthographic, Wp, Hp, shift_x, shift_y)``; None for no camera or a panoramic one."""
    if camera is None or getattr(camera, "panoramic", True):
        return None
    frame = np.array([camera.Right, camera.Up, camera.Dir], dtype=np.float64)
    matrix = np.eye(4)
    matrix[:3, :3], matrix[:3, 3] = frame, -frame @ np.asarray(camera.Loc, dtype=np.float64)
    unit = 1.0 if camera.orthographic else float(camera.ProjDist)  # (a pinhole's plane at distance 1)
    view = (float(camera.orthographic), camera.Wp / unit, camera.Hp / unit, *(s / unit for s in camera.shift))
    return tuple(tuple(float(x) for x in row) for row in matrix), view


def window(camera_space: NDArray, view: tuple) -> NDArray:
    """(N, 3) Cycles' Window coordinates (``camera_world_to_ndc``, z 0) of points ``camera_space``
    (N, 3) in the camera's space (x right, y up, z forward), for a camera ``view`` = ``(orthographic,
    Wp, Hp, shift_x, shift_y)``: its plane's size and shift at distance 1 (orthographic: its frame's
    size). A pinhole divides by the depth (0 where the depth is 0, as ``transform_perspective``)."""
    orthographic, Wp, Hp, shift_x, shift_y = (float(v) for v in view)
    x, y, z = camera_space[:, 0], camera_space[:, 1], camera_space[:, 2]
    if not orthographic:
        with np.errstate(divide="ignore", invalid="ignore"):
            x, y = np.where(z != 0.0, x / z, 0.0), np.where(z != 0.0, y / z, 0.0)
    inside = z != 0.0 if not orthographic else np.ones(len(z), bool)
    u = np.where(inside, (x - shift_x) / Wp + 0.5, 0.0)
    v = np.where(inside, (y - shift_y) / Hp + 0.5, 0.0)
    return np.stack((u, v, np.zeros_like(u)), axis=1)


#: The Object Info node's outputs rtcore reads (:class:`ObjectInfo`)
OBJECT_INFO = ("Location", "Color", "Alpha", "Object Index", "Random")


@dataclass(frozen=True)
class ObjectInfo:
    """An Object Info node's output at the hit, of the hit object (Cycles' ``svm_node_object_info``):
    ``Location`` its world position, ``Color`` and ``Alpha`` its colour, ``Object Index`` its pass index,
    ``Random`` its random number (:func:`object_random`). (The Material Index is the material's pass
    index: a constant of the graph.)"""

    output: str = "Random"


def hash_string(name: str) -> int:
    """Cycles' ``hash_string`` of a name's UTF-8 bytes (``i = i · 37 + c``, C's signed ``char``)."""
    i = 0
    for byte in name.encode("utf-8"):
        c = byte - 256 if byte >= 128 else byte
        i = (i * 37 + c) & 0xFFFFFFFF
    return i


def object_random(random_id: int | None = None, name: str | None = None) -> float:
    """Cycles' per-object random number: ``(float)random_id / 2^32`` in float32, ``random_id`` the
    depsgraph instance's, or for an object that is no instance ``hash_uint2(hash_string(name), 0)``."""
    if random_id is None:
        random_id = int(hash_uint(np.array([hash_string(name or "")], np.uint32), np.array([0], np.uint32))[0])
    return float(uint_to_float(np.array([random_id & 0xFFFFFFFF], np.uint32))[0])


@dataclass(frozen=True)
class NoiseTexture:
    """Noise Texture: ``dimensions`` 1 to 4 of ``vector`` (and ``w``), ``noise_type`` one of
    :data:`NOISE_TYPES`, ``output`` ``Fac`` or ``Color`` (:func:`noise_texture`)."""

    vector: object
    w: object
    scale: object
    detail: object
    roughness: object
    lacunarity: object
    offset: object
    gain: object
    distortion: object
    dimensions: int = 3
    noise_type: str = "FBM"
    normalize: bool = True
    output: str = "Fac"


@dataclass(frozen=True)
class VoronoiTexture:
    """Voronoi Texture: ``dimensions`` 1 to 4, ``feature`` of :data:`VORONOI_FEATURES`, ``metric`` of
    :data:`VORONOI_METRICS`, ``cell_hash`` of :data:`CELL_HASHES` (the Blender version's), ``output``
    ``Distance``, ``Color``, ``Position`` or ``W`` (:func:`voronoi_texture`)."""

    vector: object
    w: object
    scale: object
    detail: object
    roughness: object
    lacunarity: object
    smoothness: object
    exponent: object
    randomness: object
    dimensions: int = 3
    feature: str = "F1"
    metric: str = "EUCLIDEAN"
    normalize: bool = False
    cell_hash: str = "JENKINS_FLOAT"
    output: str = "Distance"


@dataclass(frozen=True)
class GradientTexture:
    """Gradient Texture of ``vector``: ``gradient_type`` of :data:`GRADIENTS`; ``output`` ``Fac`` or
    ``Color`` (grey)."""

    vector: object
    gradient_type: str = "LINEAR"
    output: str = "Fac"


@dataclass(frozen=True)
class WhiteNoiseTexture:
    """White Noise Texture: ``dimensions`` 1 to 4 of ``vector`` (and ``w``); ``output`` ``Value`` or ``Color``."""

    vector: object
    w: object
    dimensions: int = 3
    output: str = "Value"


@dataclass(frozen=True)
class MagicTexture:
    """Magic Texture: ``depth`` its turbulence depth, ``scale_first`` the Blender version's rule
    (:func:`magic`); ``output`` ``Color`` or ``Fac`` (the colour's mean)."""

    vector: object
    scale: object
    distortion: object
    depth: int = 2
    scale_first: bool = False
    output: str = "Color"


@dataclass(frozen=True)
class WaveTexture:
    """Wave Texture: ``wave_type`` of :data:`WAVE_TYPES`, ``direction`` (its bands' or rings'),
    ``profile`` of :data:`WAVE_PROFILES`; ``output`` ``Color`` (grey) or ``Fac`` (:func:`wave`)."""

    vector: object
    scale: object
    distortion: object
    detail: object
    detail_scale: object
    detail_roughness: object
    phase: object
    wave_type: str = "BANDS"
    direction: str = "X"
    profile: str = "SIN"
    output: str = "Color"


@dataclass(frozen=True)
class BrickTexture:
    """Brick Texture: its inputs, and ``row_offset`` ``(amount, frequency)`` and ``row_squash`` ``(amount,
    frequency)`` its settings; ``output`` ``Color`` or ``Fac`` (the mortar) (:func:`brick`)."""

    vector: object
    color1: object
    color2: object
    mortar: object
    scale: object
    mortar_size: object
    mortar_smooth: object
    bias: object
    brick_width: object
    row_height: object
    row_offset: tuple = (0.5, 2)
    row_squash: tuple = (1.0, 2)
    output: str = "Color"


#: The procedural texture nodes :func:`evaluate` computes (value nodes of a material graph)
NODE_TYPES = (NoiseTexture, VoronoiTexture, GradientTexture, WhiteNoiseTexture, MagicTexture, WaveTexture,
              BrickTexture)

#: Their fields that are settings, not inputs (and the leaves' that read the hit)
SETTINGS = ("dimensions", "noise_type", "normalize", "output", "feature", "metric", "cell_hash", "gradient_type",
            "object_from_world", "window", "convert_from", "convert_to", "camera_from_world", "depth", "scale_first", "wave_type", "direction", "profile", "row_offset",
            "row_squash")


def _points(vector: NDArray, w: NDArray, dimensions: int) -> NDArray:
    """(N, D) the node's point: W alone (1D), x and y (2D), the vector (3D) or the vector and W (4D)."""
    if dimensions == 1:
        return w
    if dimensions == 2:
        return vector[:, :2]
    if dimensions == 3:
        return vector
    return np.concatenate((vector, w), axis=1)


def evaluate(node, read) -> NDArray:
    """(N, 3) or (N, 1) the texture node's output at the hits; ``read(input, width)`` gives an input's
    (N, width) value (:func:`rtcore.materials.value`)."""
    if isinstance(node, NoiseTexture):
        scale = read(node.scale, 1)
        p = _points(read(node.vector, 3) * scale, read(node.w, 1) * scale, node.dimensions)
        number = lambda x: read(x, 1)[:, 0]  # noqa: E731
        value, color = noise_texture(p, np.clip(number(node.detail), 0.0, 15.0), np.maximum(number(node.roughness), 0.0),
                                     number(node.lacunarity), number(node.offset), number(node.gain),
                                     number(node.distortion), node.noise_type, node.normalize,
                                     color=node.output == "Color")
        return color if node.output == "Color" else value[:, None]
    if isinstance(node, VoronoiTexture):
        number = lambda x: read(x, 1)[:, 0]  # noqa: E731
        p = _points(read(node.vector, 3), read(node.w, 1), node.dimensions)
        distance, color, position = voronoi_texture(
            p, number(node.scale), number(node.detail), number(node.roughness), number(node.lacunarity),
            number(node.smoothness), number(node.exponent), number(node.randomness), node.feature, node.metric,
            node.normalize, node.cell_hash)
        if node.output == "Color":
            return color
        if node.output in ("Position", "W"):
            full = np.zeros((len(p), 4))  # Cycles' voronoi_position: (x, y, z, w) of each dimension's point
            place = {1: [3], 2: [0, 1], 3: [0, 1, 2], 4: [0, 1, 2, 3]}[node.dimensions]
            full[:, place] = position
            return full[:, 3:4] if node.output == "W" else full[:, :3]
        return distance[:, None]
    if isinstance(node, GradientTexture):
        f = gradient(read(node.vector, 3), node.gradient_type)[:, None]
        return np.repeat(f, 3, axis=1) if node.output == "Color" else f
    if isinstance(node, WhiteNoiseTexture):
        value, color = white_noise(_points(read(node.vector, 3), read(node.w, 1), node.dimensions))
        return color if node.output == "Color" else value[:, None]
    if isinstance(node, MagicTexture):
        color = magic(read(node.vector, 3), read(node.scale, 1)[:, 0], node.depth, read(node.distortion, 1)[:, 0],
                      node.scale_first)
        return color.mean(axis=1, keepdims=True) if node.output == "Fac" else color
    if isinstance(node, WaveTexture):
        number = lambda x: read(x, 1)[:, 0]  # noqa: E731
        f = wave(read(node.vector, 3) * read(node.scale, 1), node.wave_type, node.direction, node.profile,
                 number(node.distortion), number(node.detail), number(node.detail_scale),
                 number(node.detail_roughness), number(node.phase))[:, None]
        return np.repeat(f, 3, axis=1) if node.output == "Color" else f
    if isinstance(node, BrickTexture):
        number = lambda x: read(x, 1)[:, 0]  # noqa: E731
        tint, f = brick(read(node.vector, 3) * read(node.scale, 1), number(node.mortar_size),
                        number(node.mortar_smooth), number(node.bias), number(node.brick_width),
                        number(node.row_height), float(node.row_offset[0]), int(node.row_offset[1]),
                        float(node.row_squash[0]), int(node.row_squash[1]))
        if node.output == "Fac":
            return f[:, None]
        color1 = read(node.color1, 3)
        color1 = np.where((f != 1.0)[:, None], (1.0 - tint[:, None]) * color1 + tint[:, None] * read(node.color2, 3),
                          color1)
        return color1 * (1.0 - f[:, None]) + read(node.mortar, 3) * f[:, None]
    raise TypeError(f"procedural texture: unsupported node {type(node).__name__}")
