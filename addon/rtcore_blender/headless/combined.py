"""rtcore's path-traced Combined against Cycles', with a verdict that knows both are noisy.

``rtcore compare SCENE.blend --combined --samples N --cycles-samples M``: rtcore's
path mode at ``N`` samples per pixel and Cycles at ``M``, each rendered as two
independent halves (``N/2`` samples, two seeds), so that each renderer's noise is
measured on the picture itself: for an estimate ``m = (a + b) / 2`` of two
independent halves, ``(a - b)**2 / 4`` is an unbiased estimate of ``m``'s variance
in every pixel (:meth:`Estimate.from_halves`). The verdict (:func:`judge_combined`):

- **per object** (by IndexOB, its interior pixels: one pixel in from every edge): the
  mean of each colour channel, rtcore's against Cycles', relative to the larger of
  Cycles' channel mean and its grey level; its confidence is ``z`` standard errors of
  the difference (both renderers' variances summed over the object's pixels). An
  object passes when every channel is within ``tolerance`` plus its confidence;
- **per pixel**: both pictures blurred by a 5 x 5 box, the worst channel's difference
  relative to Cycles' blurred grey level; the share of pixels within ``pixel_tol``
  must be at least ``pixel_share``. Its expected noise: the same share that noise
  alone would leave (each blurred pixel's standard deviation from the two variances),
  reported beside it; if noise alone falls short the verdict says so (more samples).

Cycles renders with its Light Paths bounces, no denoising, no adaptive sampling, a
1 px box filter (the pixel rtcore's jittered samples cover) and clamping off (rtcore
does not clamp: a clamped reference is biased); rtcore with the bounces read from the
same settings. All changes live in memory; the .blend is never saved.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

#: The goal of issue 20: object means within 2%, 95% of pixels within 5% after a 5 x 5 blur.
TOLERANCE, PIXEL_TOL, PIXEL_SHARE, BLUR = 0.02, 0.05, 0.95, 5
#: Standard errors of a mean's confidence (two-sided 99.7% for a normal error).
Z = 3.0
#: Objects with fewer interior pixels are not judged (listed as such).
MIN_PIXELS = 16
#: A pixel's denominator is at least this share of the picture's mean grey (black pixels have no relative error).
DARK_FLOOR = 0.02


@dataclass
class Estimate:
    """A renderer's Combined at ``samples`` samples per pixel.

    Attributes
    ----------
    mean : (H, W, 3) float64
        The picture (linear RGB).
    variance : (H, W, 3) float64
        The variance of ``mean`` in each pixel (an unbiased estimate).
    samples : int
    """

    mean: NDArray
    variance: NDArray
    samples: int

    @classmethod
    def from_halves(cls, a: NDArray, b: NDArray, samples: int) -> "Estimate":
        """Two independent renders ``a``, ``b`` (H, W, 3+) of ``samples / 2`` samples each."""
        a, b = (np.asarray(x, np.float64)[..., :3] for x in (a, b))
        return cls((a + b) / 2, (a - b) ** 2 / 4, int(samples))

    @classmethod
    def from_renders(cls, renders, samples_each: int) -> "Estimate":
        """``k`` >= 2 independent renders (k, H, W, 3+) of ``samples_each`` samples each."""
        stack = np.asarray(renders, np.float64)[..., :3]
        k = len(stack)
        return cls(stack.mean(axis=0), stack.var(axis=0, ddof=1) / k, k * int(samples_each))


@dataclass
class ObjectMean:
    """One object's mean, rtcore's against Cycles' (``error``, ``confidence``: relative, worst channel)."""

    index: int
    name: str
    pixels: int
    rtcore: list
    cycles: list
    error: float
    confidence: float
    passed: bool | None  # None: too few pixels to judge

    def to_json(self) -> dict:
        return dict(self.__dict__)


@dataclass
class CombinedVerdict:
    """The noise-aware verdict of :func:`judge_combined` (``.passed``, ``.failures()``, ``.lines()``)."""

    objects: list
    within: float
    within_noise: float
    pixel_tol: float
    pixel_share: float
    tolerance: float
    samples: tuple
    result: dict = field(default_factory=dict)

    @property
    def pixels_passed(self) -> bool:
        return self.within >= self.pixel_share

    @property
    def noise_limited(self) -> bool:
        """Noise alone would leave fewer than ``pixel_share`` of the pixels within ``pixel_tol``."""
        return self.within_noise < self.pixel_share

    @property
    def passed(self) -> bool:
        return self.pixels_passed and all(o.passed is not False for o in self.objects)

    def failures(self) -> list[str]:
        """Names of the objects whose mean differs, and ``"pixels"`` if the blurred pixels do."""
        names = [o.name for o in self.objects if o.passed is False]
        return names + ([] if self.pixels_passed else ["pixels"])

    def lines(self) -> list[str]:
        """The human-readable verdict, one line per object and one for the pixels."""
        rt, cy = self.samples
        out = [f"Combined: rtcore path {rt} samples against Cycles {cy} (object means within "
               f"{self.tolerance:.0%} + {Z:g} standard errors)"]
        for o in self.objects:
            state = {True: "ok", False: "DIFFERS", None: "too small"}[o.passed]
            out.append(f"  {o.name:<24} {o.pixels:6d} px  mean {o.error:+7.2%} ± {o.confidence:.2%}  {state}")
        out.append(f"  pixels within {self.pixel_tol:.0%} after a {BLUR}x{BLUR} blur: {self.within:.1%} "
                   f"(needed {self.pixel_share:.0%}; noise alone allows {self.within_noise:.1%})"
                   + ("  DIFFERS" if not self.pixels_passed else "  ok")
                   + (" [too few samples for this criterion]" if self.noise_limited else ""))
        return out

    def to_json(self) -> dict:
        return {"passed": self.passed, "failures": self.failures(), "objects": [o.to_json() for o in self.objects],
                "within": self.within, "within_noise": self.within_noise, "noise_limited": self.noise_limited,
                "pixel_tol": self.pixel_tol, "pixel_share": self.pixel_share, "tolerance": self.tolerance,
                "samples": list(self.samples)}


def erf(x: NDArray) -> NDArray:
    """The error function, elementwise (Abramowitz & Stegun 7.1.26: absolute error below 1.5e-7)."""
    x = np.asarray(x, np.float64)
    t = 1.0 / (1.0 + 0.3275911 * np.abs(x))
    poly = t * (0.254829592 + t * (-0.284496736 + t * (1.421413741 + t * (-1.453152027 + t * 1.061405429))))
    return np.sign(x) * (1.0 - poly * np.exp(-np.minimum(x * x, 700.0)))


def box_blur(image: NDArray, k: int = BLUR) -> NDArray:
    """(H, W, C) mean over ``k`` x ``k`` windows, the edges padded by reflection."""
    pad = k // 2
    padded = np.pad(image, ((pad, pad), (pad, pad), (0, 0)), mode="reflect")
    # Summed-area table: each window's sum from four corners
    c = np.pad(np.cumsum(np.cumsum(padded, axis=0), axis=1), ((1, 0), (1, 0), (0, 0)))
    return (c[k:, k:] - c[:-k, k:] - c[k:, :-k] + c[:-k, :-k]) / (k * k)


def interior(index: NDArray, other: NDArray | None = None) -> NDArray:
    """(H, W) bool: pixels whose four neighbours have the same index (and ``other`` agrees)."""
    inside = np.ones(index.shape, bool) if other is None else index == other
    padded = np.pad(index, 1, mode="edge")
    h, w = index.shape
    for dy, dx in ((0, 1), (2, 1), (1, 0), (1, 2)):
        inside &= padded[dy:dy + h, dx:dx + w] == index
    return inside


def object_means(rt: Estimate, cy: Estimate, index: NDArray, names: dict | None = None, *,
                 tolerance: float = TOLERANCE, z: float = Z, cy_index: NDArray | None = None,
                 min_pixels: int = MIN_PIXELS) -> list[ObjectMean]:
    """One :class:`ObjectMean` per pass index > 0 of ``index`` (H, W) (Cycles' ``cy_index`` must agree)."""
    names = names or {}
    inside = interior(np.asarray(index), None if cy_index is None else np.asarray(cy_index))
    out = []
    for k in np.unique(index[index > 0]):
        mask = inside & (index == k)
        n = int(mask.sum())
        name = str(names.get(int(k), f"index {int(k)}"))
        if n < min_pixels:
            out.append(ObjectMean(int(k), name, n, [], [], math.nan, math.nan, None))
            continue
        a, b = rt.mean[mask].mean(axis=0), cy.mean[mask].mean(axis=0)
        # The difference's standard error from both renderers' per-pixel variances
        se = np.sqrt(rt.variance[mask].sum(axis=0) + cy.variance[mask].sum(axis=0)) / n
        scale = np.maximum(np.maximum(b, b.mean()), 1e-12)
        error, confidence = (a - b) / scale, z * se / scale
        worst = int(np.argmax(np.abs(error) - confidence))
        passed = bool(np.all(np.abs(error) <= tolerance + confidence))
        out.append(ObjectMean(int(k), name, n, a.tolist(), b.tolist(), float(error[worst]),
                              float(confidence[worst]), passed))
    return out


def blurred_pixels(rt: Estimate, cy: Estimate, pixel_tol: float = PIXEL_TOL, k: int = BLUR) -> tuple[NDArray, NDArray]:
    """(H, W) each blurred pixel's relative error and the probability that noise alone keeps it
    within ``pixel_tol`` (each channel normal with the blurred variances of both renderers)."""
    a, b = box_blur(rt.mean, k), box_blur(cy.mean, k)
    # The variance of a k x k mean of independent pixels: the mean variance over k * k
    sigma = np.sqrt(np.maximum(box_blur(rt.variance, k) + box_blur(cy.variance, k), 0.0) / (k * k))
    grey = b.mean(axis=2)
    scale = np.maximum(grey, DARK_FLOOR * max(float(grey.mean()), 1e-12))[..., None]
    error = (np.abs(a - b) / scale).max(axis=2)
    with np.errstate(divide="ignore"):
        chance = erf(pixel_tol * scale / (np.sqrt(2.0) * sigma))
    return error, np.prod(np.where(sigma > 0, chance, 1.0), axis=2)


def judge_combined(rt: Estimate, cy: Estimate, index: NDArray, names: dict | None = None, *,
                   tolerance: float = TOLERANCE, pixel_tol: float = PIXEL_TOL, pixel_share: float = PIXEL_SHARE,
                   z: float = Z, cy_index: NDArray | None = None, min_pixels: int = MIN_PIXELS) -> CombinedVerdict:
    """The noise-aware verdict on rtcore's Combined ``rt`` against Cycles' ``cy``.

    Parameters
    ----------
    rt, cy : Estimate
        The two pictures (H, W, 3) with their per-pixel variances.
    index : (H, W) int
        IndexOB (rtcore's); ``cy_index``: Cycles', if given only pixels where both agree count.
    names : dict, optional
        Pass index -> object name (the verdict names the objects that differ).
    tolerance, pixel_tol, pixel_share, z
        Object means within ``tolerance`` + ``z`` standard errors; ``pixel_share`` of the
        blurred pixels within ``pixel_tol``.

    Returns
    -------
    CombinedVerdict
    """
    objects = object_means(rt, cy, index, names, tolerance=tolerance, z=z, cy_index=cy_index, min_pixels=min_pixels)
    error, chance = blurred_pixels(rt, cy, pixel_tol)
    return CombinedVerdict(objects, float(np.mean(error <= pixel_tol)), float(chance.mean()), pixel_tol, pixel_share,
                           tolerance, (rt.samples, cy.samples))
