"""Cycles' Sobol-Burley sampling pattern: path mode's random numbers, stratified over a pixel's samples.

Independent random numbers (``np.random``) make a pixel's samples clump by chance: two samples
of one pixel may send their first bounce the same way while a bright patch of the room goes
unsampled. Cycles draws its numbers from a *shuffled, Owen-scrambled Sobol sequence*
(Brent Burley, "Practical Hash-based Owen Scrambling", JCGT 2020; Cycles'
``kernel/sample/sobol_burley.h``, its Sobol-Burley pattern and the basis of its blue-noise
ones): the ``2^k`` samples of a pixel are, in a dimension set's 4 dimensions, a ``(3, k, 4)``-net
(every box of volume ``2^(3-k)`` holds exactly 8), and in its first two a ``(0, k, 2)``-net
(every box of area ``2^-k`` of the unit square exactly one sample), and still each number is
uniform and every pixel's pattern independent of the others.

How it works (Burley's construction, as Cycles'):

- the Sobol sequence: sample ``i``'s coordinate in dimension ``d`` is the XOR of the
  direction numbers :data:`SOBOL_DIRECTIONS` ``[d][b]`` of the bits ``b`` set in ``i``
  (dimension 0: the bits of ``i`` reversed, van der Corput);
- *padding* instead of a high-dimensional sequence: a path's numbers come in *dimension sets*
  of up to 4; each set is its own 4D sequence, decorrelated from the others by the set's
  hash in the seed;
- *Owen scrambling* (:func:`nested_uniform_scramble`: each bit flipped by a hash of the bits
  above it) randomises every coordinate while keeping the net's strata; the same scramble of
  the sample *index* shuffles the order of the samples (within the first ``2^k``:
  :func:`index_mask`), so that sets do not line up;
- every pixel's seed is a hash of its position and the render's seed
  (:func:`pixel_seed`, Cycles' ``path_rng_pixel_init``), so the numbers depend only on
  (pixel, sample, dimension set, seed): not on tiles, wavefronts or workers.

:func:`sobol_burley` is the fast, vectorised form (arrays of ``uint32``; the Sobol points of
a sample count tabulated once, :func:`sobol_points`); :func:`sobol_burley_slow` its slow and
obvious twin (one sample in Python integers, the direction numbers from their primitive
polynomials), compared per sample in ``tests/test_sampling_pattern.py``. :class:`Pattern` and
:class:`Draws` hand the numbers to path mode (:mod:`rtcore.path`).
"""

from __future__ import annotations

import functools

import numpy as np
from numpy.typing import NDArray

#: Cycles' ``sobol_burley_table`` (``kernel/tables.h``): the direction numbers of the first four
#: Sobol dimensions (Joe and Kuo's, dimensions 1-4), bit-reversed, one per bit of the sample index
SOBOL_DIRECTIONS = np.array([
    [1 << b for b in range(32)],
    [0x00000001, 0x00000003, 0x00000005, 0x0000000f, 0x00000011, 0x00000033, 0x00000055, 0x000000ff,
     0x00000101, 0x00000303, 0x00000505, 0x00000f0f, 0x00001111, 0x00003333, 0x00005555, 0x0000ffff,
     0x00010001, 0x00030003, 0x00050005, 0x000f000f, 0x00110011, 0x00330033, 0x00550055, 0x00ff00ff,
     0x01010101, 0x03030303, 0x05050505, 0x0f0f0f0f, 0x11111111, 0x33333333, 0x55555555, 0xffffffff],
    [0x00000001, 0x00000003, 0x00000006, 0x00000009, 0x00000017, 0x0000003a, 0x00000071, 0x000000a3,
     0x00000116, 0x00000339, 0x00000677, 0x000009aa, 0x00001601, 0x00003903, 0x00007706, 0x0000aa09,
     0x00010117, 0x0003033a, 0x00060671, 0x000909a3, 0x00171616, 0x003a3939, 0x00717777, 0x00a3aaaa,
     0x01170001, 0x033a0003, 0x06710006, 0x09a30009, 0x16160017, 0x3939003a, 0x77770071, 0xaaaa00a3],
    [0x00000001, 0x00000003, 0x00000004, 0x0000000a, 0x0000001f, 0x0000002e, 0x00000045, 0x000000c9,
     0x0000011b, 0x000002a4, 0x0000079a, 0x00000b67, 0x0000101e, 0x0000302d, 0x00004041, 0x0000a0c3,
     0x0001f104, 0x0002e28a, 0x000457df, 0x000c9bae, 0x0011a105, 0x002a7289, 0x0079e7db, 0x00b6dba4,
     0x0100011a, 0x030002a7, 0x0400079e, 0x0a000b6d, 0x1f001001, 0x2e003003, 0x45004004, 0xc900a00a],
], dtype=np.uint32)
#: The largest set of dimensions stratified together (Cycles' ``sobol_burley_sample_4D``)
DIMENSIONS = 4
#: Cycles' seed constants of ``sobol_burley_sample_4D``: the index shuffle's, then each dimension's scramble
SHUFFLE_SEED = 0xc2c1a055
SCRAMBLE_SEEDS = (0x39468210, 0xe9d8a845, 0x5f32b482, 0x1524cc56)
#: The Joe-Kuo primitive polynomials of Sobol dimensions 2-4 (degree ``s``, coefficients ``a``,
#: initial ``m``), from which :func:`direction_numbers` builds the slow twin's numbers
JOE_KUO = ((1, 0, (1,)), (2, 1, (1, 3)), (3, 1, (1, 3, 1)))

U32 = np.uint32


def reverse_bits(x: NDArray) -> NDArray:
    """(n,) ``uint32``: the 32 bits of each of ``x`` (n,) in reverse order."""
    x = np.atleast_1d(np.asarray(x, dtype=U32))
    # Swap halves, bytes, nibbles, pairs and bits
    x = (x >> U32(16)) | (x << U32(16))
    x = ((x & U32(0xff00ff00)) >> U32(8)) | ((x & U32(0x00ff00ff)) << U32(8))
    x = ((x & U32(0xf0f0f0f0)) >> U32(4)) | ((x & U32(0x0f0f0f0f)) << U32(4))
    x = ((x & U32(0xcccccccc)) >> U32(2)) | ((x & U32(0x33333333)) << U32(2))
    return ((x & U32(0xaaaaaaaa)) >> U32(1)) | ((x & U32(0x55555555)) << U32(1))


def reversed_bit_owen(n: NDArray, seed) -> NDArray:
    """(n,) ``uint32``: Cycles' ``reversed_bit_owen``, Owen scrambling of bit-reversed integers
    ``n`` (n,) by ``seed`` (a scalar or (n,)): each bit flipped by a hash of the bits below it
    (above it, once reversed back)."""
    n, seed = np.atleast_1d(np.asarray(n, dtype=U32)), np.asarray(seed, dtype=U32)
    n = n ^ (n * U32(0x3d20adea))
    n = n + seed
    n = n * ((seed >> U32(16)) | U32(1))
    n = n ^ (n * U32(0x05526c56))
    return n ^ (n * U32(0x53a22864))


def nested_uniform_scramble(i: NDArray, seed) -> NDArray:
    """(n,) ``uint32``: Owen scrambling of integers ``i`` (n,) (Cycles' ``nested_uniform_scramble``):
    a bijection of the integers that maps each block ``[j 2^k, (j + 1) 2^k)`` onto one such block."""
    return reverse_bits(reversed_bit_owen(reverse_bits(i), seed))


def hash_hp(i: NDArray) -> NDArray:
    """(n,) ``uint32``: Cycles' ``hash_hp_uint`` (a Hash Prospector mixer) of ``i`` (n,)."""
    i = np.atleast_1d(np.asarray(i, dtype=U32))
    i = i ^ (i >> U32(16))
    i = i * U32(0x21f0aaad)
    i = i ^ (i >> U32(15))
    i = i * U32(0xd35a2d97)
    i = i ^ (i >> U32(15))
    return i ^ U32(0xe6fe3beb)


def pixel_seed(x: NDArray, y: NDArray, seed: int = 0) -> NDArray:
    """(n,) ``uint32``: the pattern's seed of pixels ``(x, y)`` (n,) (integers) in the render of
    ``seed``: Cycles' ``hash_iqnt2d(x, y) ^ seed`` (``path_rng_pixel_init``), mixed once more by
    :func:`hash_hp`, since Owen scrambling needs "well randomized" seeds (``sobol_burley.h``):
    without it neighbouring pixels' errors correlate (up to -0.08 between rows,
    ``tests/test_sampling_pattern.py``), which a blurred comparison reads as extra noise."""
    x = (np.asarray(x, dtype=np.int64) & 0xffffffff).astype(U32)
    y = (np.asarray(y, dtype=np.int64) & 0xffffffff).astype(U32)
    qx = U32(1103515245) * ((x >> U32(1)) ^ y)
    qy = U32(1103515245) * ((y >> U32(1)) ^ x)
    return hash_hp((U32(1103515245) * (qx ^ (qy >> U32(3)))) ^ hash_hp(np.uint32(int(seed) & 0xffffffff)))


def index_bits(samples: int) -> int:
    """The bits of a sample index that a render of ``samples`` shuffles: ``2^bits >= samples``."""
    return max(int(samples) - 1, 0).bit_length()


def index_mask(samples: int) -> int:
    """Cycles' ``sobol_index_mask`` for ``samples``: the low :func:`index_bits` bits, reversed
    (the shuffled index stays below ``2^bits``: a render's samples are one shuffle of the first
    ``2^bits`` points, each pixel's a net)."""
    return int(reverse_bits(np.uint32((1 << index_bits(samples)) - 1))[0])


@functools.lru_cache(maxsize=8)
def sobol_points(bits: int) -> NDArray:
    """(4, 2^bits) ``uint32``: the first ``2^bits`` points of the four Sobol dimensions, bit-reversed
    (as Owen scrambling takes them), at column ``r`` the point of index ``reverse(r)`` (``r``: the
    index as :func:`sobol_burley` keeps it, bit-reversed, shifted down to ``bits`` bits)."""
    r = np.arange(1 << bits, dtype=U32)
    index = reverse_bits(r << U32(32 - bits)) if bits else r
    points = np.zeros((DIMENSIONS, len(r)), U32)
    for d in range(DIMENSIONS):  # a loop over dimensions and index bits, once per sample count
        for b in range(bits):
            points[d] ^= np.where((index >> U32(b)) & U32(1), SOBOL_DIRECTIONS[d, b], U32(0))
    return points


def sobol_burley(sample: NDArray, dimension_set: int, seed: NDArray, samples: int,
                 dims: int = DIMENSIONS) -> NDArray:
    """(n, dims) numbers in [0, 1): samples ``sample`` (n,) of the pixels of pattern seeds ``seed``
    (n,) (:func:`pixel_seed`) in the dimension set ``dimension_set`` (an int; different sets are
    uncorrelated), for a render of ``samples`` a pixel: Cycles' ``sobol_burley_sample_4D``, its
    first ``dims`` (at most 4) coordinates."""
    if not 1 <= dims <= DIMENSIONS:
        raise ValueError(f"dims={dims}: a dimension set has 1 to {DIMENSIONS} dimensions")
    bits = index_bits(samples)
    seed = np.asarray(seed, dtype=U32) ^ hash_hp(np.uint32(int(dimension_set) & 0xffffffff))
    # The sample index shuffled (an Owen scramble, kept bit-reversed) and limited to the render's samples
    shuffled = reversed_bit_owen(reverse_bits(np.asarray(sample, dtype=U32)), seed ^ U32(SHUFFLE_SEED))
    column = (shuffled >> U32(32 - bits)).astype(np.intp) if bits else np.zeros(len(shuffled), np.intp)
    points = sobol_points(bits)
    out = np.empty((len(column), dims))
    for d in range(dims):  # a loop over the set's dimensions
        # The Sobol point, Owen scrambled, reversed back to a binary fraction
        scrambled = reverse_bits(reversed_bit_owen(points[d, column], seed ^ U32(SCRAMBLE_SEEDS[d])))
        out[:, d] = scrambled * 2.0 ** -32
    return out


# -- the slow, obvious twin: one sample in Python integers --------------------------------------------


def direction_numbers(dimension: int, bits: int = 32) -> list[int]:
    """Sobol dimension ``dimension``'s (0-3) direction numbers ``v_1 .. v_bits`` as binary
    fractions of 32 bits (``v_k = m_k / 2^k``), from its primitive polynomial (:data:`JOE_KUO`) by
    Bratley and Fox's recurrence ``m_k = 2 a_1 m_{k-1} ^ ... ^ 2^s m_{k-s} ^ m_{k-s}``."""
    if dimension == 0:
        return [1 << (32 - k) for k in range(1, bits + 1)]
    s, a, m = JOE_KUO[dimension - 1]
    m = list(m)
    for k in range(s, bits):
        new = m[k - s] ^ (m[k - s] << s)
        for j in range(1, s):
            if (a >> (s - 1 - j)) & 1:
                new ^= m[k - j] << j
        m.append(new)
    return [m[k - 1] << (32 - k) for k in range(1, bits + 1)]


def _reverse_slow(x: int) -> int:
    return int(format(x & 0xffffffff, "032b")[::-1], 2)


def _owen_slow(n: int, seed: int) -> int:
    """``reversed_bit_owen`` in Python integers (each product taken modulo 2^32)."""
    mask = 0xffffffff
    n = (n ^ (n * 0x3d20adea)) & mask
    n = (n + seed) & mask
    n = (n * ((seed >> 16) | 1)) & mask
    n = (n ^ (n * 0x05526c56)) & mask
    return (n ^ (n * 0x53a22864)) & mask


def _hash_slow(i: int) -> int:
    mask = 0xffffffff
    i ^= i >> 16
    i = (i * 0x21f0aaad) & mask
    i ^= i >> 15
    i = (i * 0xd35a2d97) & mask
    i ^= i >> 15
    return i ^ 0xe6fe3beb


def sobol_burley_slow(sample: int, dimension_set: int, seed: int, samples: int) -> tuple[float, ...]:
    """One sample of :func:`sobol_burley` (its 4 coordinates), step by step in Python integers."""
    seed ^= _hash_slow(dimension_set & 0xffffffff)
    bits = max(samples - 1, 0).bit_length()
    # Shuffle the index: Owen-scramble it, keep its low bits
    index = _reverse_slow(_owen_slow(_reverse_slow(sample), seed ^ SHUFFLE_SEED)) % (1 << bits)
    out = []
    for d in range(DIMENSIONS):
        point = 0
        for b, v in enumerate(direction_numbers(d)):
            if (index >> b) & 1:
                point ^= v
        scrambled = _reverse_slow(_owen_slow(_reverse_slow(point), seed ^ SCRAMBLE_SEEDS[d]))
        out.append(scrambled / 2**32)
    return tuple(out)


# -- a render's numbers, as path mode draws them --------------------------------------------------------

#: The dimension set of the pixel filter's offsets (Cycles' ``PRNG_FILTER``, the best stratified)
FILTER_SET = 0
#: The dimension set of the AO pass's rays at the first hit (Cycles' ``PRNG_SURFACE_AO``)
AO_SET = 1
#: A bounce's sets: its ``c``-th draw is set ``(depth + 1) << BOUNCE_SHIFT | c`` (one set per draw,
#: however many lights a scene has: no two draws of a path share a set)
BOUNCE_SHIFT = 16


class Pattern:
    """The Sobol-Burley numbers of a render of ``samples`` a pixel and ``seed``: per pixel
    (:meth:`pixel_seeds`), the filter's offsets (:meth:`filter`), the AO pass's rays (:meth:`ao`)
    and each bounce's draws (:meth:`bounce`)."""

    def __init__(self, samples: int, seed: int = 0):
        self.samples, self.seed = int(samples), int(seed)

    def pixel_seeds(self, x: NDArray, y: NDArray) -> NDArray:
        """(n,) ``uint32`` the pattern seeds of pixels ``(x, y)`` (n,) (:func:`pixel_seed`)."""
        return pixel_seed(np.floor(np.asarray(x, dtype=np.float64)), np.floor(np.asarray(y, dtype=np.float64)),
                          self.seed)

    def filter(self, seeds: NDArray, sample: NDArray) -> NDArray:
        """(n, 2) the offsets in the unit square of samples ``sample`` (n,) of the pixels ``seeds`` (n,)."""
        return sobol_burley(sample, FILTER_SET, seeds, self.samples, dims=2)

    def ao(self, seeds: NDArray, sample: NDArray) -> NDArray:
        """(n, 2) the numbers of the AO pass's rays of samples ``sample`` (n,) of the pixels ``seeds`` (n,)."""
        return sobol_burley(sample, AO_SET, seeds, self.samples, dims=2)

    def bounce(self, seeds: NDArray, sample: NDArray, depth: int) -> "Draws":
        """The draws at bounce ``depth`` of the paths of samples ``sample`` (n,) of pixels ``seeds`` (n,)."""
        return Draws(self, seeds, sample, (int(depth) + 1) << BOUNCE_SHIFT)


class Draws:
    """One bounce's numbers for its paths (n), handed out as ``numpy.random.Generator.random``
    does: each :meth:`random` call is the next dimension set, so a bounce's draws (a light's
    position, a lobe and its direction, Russian roulette) are each stratified over the pixel's
    samples and uncorrelated with one another."""

    def __init__(self, pattern: Pattern, seeds: NDArray, sample: NDArray, first_set: int):
        self.pattern, self.seeds, self.sample, self.next_set = pattern, seeds, sample, first_set

    def random(self, size) -> NDArray:
        """(n,) or (n, k) numbers in [0, 1) for ``size`` ``n`` or ``(n, k)`` (n: the paths'
        count); ``k`` above 4 takes more than one set."""
        n, k = (size, None) if np.ndim(size) == 0 else (size[0], size[1])
        if n != len(self.seeds):
            raise ValueError(f"{n} numbers asked of a bounce of {len(self.seeds)} paths")
        columns = []
        for start in range(0, k or 1, DIMENSIONS):  # a loop over the sets a draw of k > 4 takes
            dims = min(DIMENSIONS, (k or 1) - start)
            columns.append(sobol_burley(self.sample, self.next_set, self.seeds, self.pattern.samples, dims))
            self.next_set += 1
        out = np.concatenate(columns, axis=1)
        return out[:, 0] if k is None else out
