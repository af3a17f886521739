"""compare's verdict, object by object: does rtcore see each object as Cycles does? (no bpy)

Every object (pass index) seen on :data:`MIN_PIXELS` pixels or more in either
image is judged; smaller ones are listed, not judged (a handful of pixels
holds no IoU worth the name). An object passes when:

- its *judged IoU* (:mod:`.metrics`: the pixels blamed on other objects and
  the edge ties left out) reaches what it needs. An object may have
  ``allowed`` blamed pixels (:func:`allowed_pixels`), and needs the judged
  IoU it would have with exactly that many: ``both / (both + allowed)``
  (``both``: the pixels both engines see it on), or the caller's ``iou`` if
  that is lower:

  * an **exact** object (traced as Cycles traces it: triangle meshes, and
    boxes and planes, the same surfaces as Blender's cube and plane): none,
    so 1.0, unless the caller asks for less (``iou``);
  * an exact mesh with an **alpha cut-out of a Linear or Cubic texture**
    (the fact ``cutout_fringe``): its blamed pixels on its edges only
    (``blamed_on_edges``: on its outline or a hole's in both images). Cycles' single
    sample decides the pixels whose interpolated alpha is near the threshold
    at random (docs/addon.md; measured on glTF's "blender_global_test": 1 px
    at 160 px wide, 5 px at 400, every one on such an edge), and the dots of the
    stipple Cycles' sample leaves on the fringe below the threshold
    (``blamed_stipple``: pixels only Cycles shows it on, with none of it around in
    Cycles' image), and those whose ray meets it in its *texel fringe*
    (``blamed_in_fringe``, :mod:`.cutout_fringe`: the texels Cycles' lookup weighs
    there straddle the threshold; where texels are smaller than pixels a one-texel gap
    or sliver shows as a lone pixel in one image: bp_callab's logos at 400 px, 1 px
    each). The surface under such a cut-out is not blamed for their
    coplanar pixels (the cut-out is, as an approximated object); a blamed pixel
    inside the mask, away from every edge and the texel fringe, still fails;
  * an exact mesh with any other cut-out (a Closest texture's, or a colour attribute's
    opacity interpolated across its triangles: the fact ``cutout_band``): its edges are
    Cycles' own, so only its blamed pixels in its *band* (``blamed_in_band``,
    :mod:`.cutout_fringe`: the ray meets its uncut surface, where the engine that shows it
    sees it, at an opacity in (0, threshold), on which Cycles' one sample stops at random,
    or on the threshold itself); there its depth and normals are not compared where the
    engines see two of its layers (``band_layers``);
  * an **analytic sphere** against Cycles' tessellated mesh: the mesh holds
    the sphere shrunk by its inscribed ratio ``rho``, so its silhouette covers
    at least ``rho**2`` of the sphere's (``iou_bound``, docs/cycles-checks.md):
    ``ceil((1 - rho**2) * N)`` pixels of its ``N``, plus
    :data:`OUTLINE_FLIP_FRACTION` of its outline's length ``2 sqrt(pi N)``
    (rounded up) for the pixel sampling of that thin band;
  * any other analytic object (CSG with spheres: no bound is computed from
    its mesh): :data:`ANALYTIC_IOU`, or the caller's ``iou``;

- for exact objects, the 99th percentile of the relative depth error where
  both see it is at most ``depth_rel``, and on a flat-shaded one the normals
  inside its faces are within :data:`.metrics.NORMAL_LIMIT_DEG` of Cycles';
- objects whose surfaces coincide (duplicates at one place, :data:`.metrics.COINCIDENT_MIN_PIXELS`)
  are *stochastic*: which of them a ray reports is each engine's tie-break, so each is judged by
  their union (the group's figures, as above), and its verdict names the others;
- an object rtcore left out because its opacity is below the alpha threshold (the export report's
  reason, :data:`BELOW_THRESHOLD`) is *stochastic* where Cycles shows it as a stipple (its pixels'
  :func:`.metrics.clustered` share at most :data:`STIPPLE_CLUSTERED`): Cycles' one sample stops on
  such a surface at random (docs/addon.md: 6.9 % of a card of opacity 0.16, 14.3 % at 0.3, other
  pixels with each seed; 100 % from the threshold on), or where it covers at most
  :data:`STIPPLE_SHARE` of its footprint (a dense stipple: the Bevy workflow's rocks of opacity
  0.49, 51 %). It passes, named so; a solid patch of it in Cycles still fails;
- an object seen behind a volume (a Volume object, or a mesh whose material has a Volume and no
  Surface, or a world volume: the result's ``volumes``) is *stochastic* on the pixels where Cycles
  shows the background there (:mod:`.metrics`' *scattered* pixels, ``behind_volume``): Cycles'
  data passes never show a volume, and its one sample writes what is behind only where the path
  crosses the volume without scattering (docs/addon.md: behind a 2 m cube of Principled Volume the
  floor on 91 % of it at density 0.05, 61 % at 0.3, 19 % at 1 on bpy 4.5, 38-60 % whatever the
  density on 5.3; always behind an absorption-only volume); rtcore leaves the volume out and
  draws what is behind everywhere. Those pixels are left out of its blame and named; it passes or
  fails on the rest. The volumes are named (the result's ``volumes``; the summary's line); Cycles
  shows a volume on no pixel, but where it lies inside a Transparent BSDF surface (the data passes
  see through it) it writes the volume where its sample scattered inside: such pixels (behind the
  volume's surface) are stochastic too, and the volume (``volume, not drawn``) passes on them,
  named so; seen anywhere else, it fails;
- rtcore exported it at all (Cycles shows it and rtcore has no object of
  that pass index: it fails, with the export report's reason when rtcore
  skipped it on purpose: the fact ``skipped``).

:func:`judge` reads the result dict of :func:`.compare.compare_blend` (so a
verdict with other thresholds needs no new render).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from .metrics import EXACT_SHAPES, NORMAL_LIMIT_DEG

#: The export report's words for an object left out as below the alpha threshold (the reasons of material/opacity.py and cutout.py).
BELOW_THRESHOLD = "below the alpha threshold"
#: The export report's words for a volume (:data:`..volumes.NOT_DRAWN`): not drawn, by either engine.
VOLUME_NOT_DRAWN = "a volume: not drawn"
#: Largest :func:`.metrics.clustered` share of a stipple (a random one of density 0.2 has 0.59).
STIPPLE_CLUSTERED = 0.6
#: Or: the largest share of its footprint (where it is in front of what rtcore's data passes show,
#: :func:`.see_through_ties.see_through_footprints`) a stipple covers (measured: 51 % at opacity 0.49;
#: a solid patch, an object rtcore lost, covers all of it).
STIPPLE_SHARE = 0.8

#: Objects seen on fewer pixels than this in both images are listed, not judged.
MIN_PIXELS = 60

#: Default largest 99th percentile of an exact object's relative planar-depth error.
DEPTH_REL = 1e-4

#: Judged IoU an analytic object without a tessellation bound needs (CSG with spheres); below the
#: smallest measured on blend/'s CSG (0.9987) and the bound of a 32-segment UV sphere (0.981).
ANALYTIC_IOU = 0.98

#: Pixels of an analytic sphere's outline that sampling may flip, as a fraction of the outline's
#: length 2 sqrt(pi N) (N its pixels). The silhouettes differ in the thin band between the sphere
#: and its inscribed mesh, of area (1 - rho**2) N at most; how many pixel centres that band holds
#: varies with where the outline falls on the pixel grid. Measured (a disc of radius R against the
#: disc of radius rho R, the widest band the mesh can leave, rho**2 = 0.981 of Blender's 32 x 16
#: UV sphere; 80 radii of 4.3-30 px x 1000 random centres, seed 1): the band holds at most
#: ceil((1 - rho**2) N) + 0.081 x outline pixel centres in 99% of the cases (0.131 in 99.9%,
#: 0.235 at worst); this is that 99th percentile. On the 99 spheres of 60 px or more of the
#: 210-file sweep (160 and 400 px wide; 54-171 px ones failed the old rho**2 IoU on 2-3 px), none
#: had more blamed pixels than ceil((1 - rho**2) N).
OUTLINE_FLIP_FRACTION = 0.081


@dataclass
class ObjectVerdict:
    """One pass index: what it is, its figures, and what is wrong with it (``problems``)."""

    index: int
    names: list[str]
    kind: str  # "exact", "analytic", "not exported" or "volume, not drawn"
    pixels: int  # the larger of its pixel counts in the two images
    judged: bool
    iou: float | None
    judged_iou: float | None
    needs_iou: float | None
    depth_rel_p99: float | None
    problems: list[str] = field(default_factory=list)
    stochastic: str = ""  # why (part of) its mask is not comparable (coincident surfaces, a volume), judged as what

    @property
    def passed(self) -> bool:
        return not self.problems

    @property
    def label(self) -> str:
        """``"Decal (index 3)"``."""
        return f"{','.join(self.names) or 'an unnamed object'} (index {self.index})"

    def line(self) -> str:
        """The pass/fail line of :func:`.summary.summary_lines`."""
        if not self.judged:
            return f"  --   {self.label}, {self.kind}: {self.pixels} px, fewer than {MIN_PIXELS}: not judged"
        status = "pass" if self.passed else "FAIL"
        figures = f"IoU {_num(self.iou, '.5f')}, judged {_num(self.judged_iou, '.5f')} (needs {self.needs_iou:.5f})"
        if self.kind == "exact":
            figures += f", depth rel p99 {_num(self.depth_rel_p99, '.1e')}"
        if self.stochastic:
            figures = f"stochastic ({self.stochastic}): {figures}"
        return f"  {status} {self.label}, {self.kind}, {self.pixels} px: {figures}" + (
            f": {'; '.join(self.problems)}" if self.problems else "")

    def to_json(self) -> dict:
        return {"index": self.index, "names": list(self.names), "kind": self.kind, "pixels": self.pixels,
                "judged": self.judged, "passed": self.passed, "iou": self.iou, "judged_iou": self.judged_iou,
                "needs_iou": self.needs_iou, "depth_rel_p99": self.depth_rel_p99, "problems": list(self.problems),
                "stochastic": self.stochastic}


@dataclass
class Verdict:
    """The per-object verdict of one comparison (:func:`judge`); ``result`` is the whole compare result."""

    file: str
    objects: list[ObjectVerdict]
    iou: float | None
    depth_rel: float
    min_pixels: int
    result: dict = field(default_factory=dict, repr=False)

    @property
    def passed(self) -> bool:
        return all(o.passed for o in self.objects)

    @property
    def picture(self) -> str | None:
        """The ``rtcore | Cycles | differences`` PNG, if one was written."""
        return self.result.get("picture")

    def failures(self) -> list[ObjectVerdict]:
        return [o for o in self.objects if not o.passed]

    def lines(self) -> list[str]:
        """One line per object, then the verdict's."""
        return [o.line() for o in self.objects] + [self.summary()]

    def summary(self) -> str:
        judged = [o for o in self.objects if o.judged]
        small = len(self.objects) - len(judged)
        rest = f" ({small} smaller not judged)" if small else ""
        failed = self.failures()
        if not failed:
            return f"verdict: pass: every object of {self.min_pixels} px or more matches Cycles ({len(judged)} judged{rest})"
        return f"verdict: FAIL: {len(failed)} of {len(judged)} objects differ from Cycles: " + \
            ", ".join(o.label for o in failed)

    def message(self) -> str:
        """The failure text: the file, each failing object and why, the picture."""
        lines = [f"{self.file}: rtcore does not match Cycles on {len(self.failures())} object(s):"]
        lines += [o.line() for o in self.failures()]
        if self.picture:
            lines.append(f"  picture (rtcore | Cycles | differences): {self.picture}")
        return "\n".join(lines)

    def to_json(self) -> dict:
        return {"passed": self.passed, "iou": self.iou, "depth_rel": self.depth_rel, "min_pixels": self.min_pixels,
                "objects": [o.to_json() for o in self.objects], "failures": [o.label for o in self.failures()]}


def _num(value, fmt: str) -> str:
    return "-" if value is None else format(value, fmt)


def kind_of(m: dict) -> str:
    """``exact``, ``analytic``, ``not exported`` or ``volume, not drawn`` for one object's metrics."""
    shapes = set(m.get("shapes") or ())
    if not shapes:
        return "volume, not drawn" if VOLUME_NOT_DRAWN in (m.get("skipped") or "") else "not exported"
    return "exact" if shapes <= EXACT_SHAPES else "analytic"


def allowed_pixels(m: dict, kind: str) -> int | None:
    """The blamed pixels an object may have (the module's rule); None: judged by
    :data:`ANALYTIC_IOU` instead (an analytic object with no tessellation bound)."""
    if kind == "analytic" and "iou_bound" in m:
        n = max(m["pixels_rtcore"], m["pixels_cycles"])
        facets = math.ceil((1.0 - m["iou_bound"]) * n)
        outline = math.ceil(OUTLINE_FLIP_FRACTION * 2.0 * math.sqrt(math.pi * n))
        return facets + outline
    if kind == "analytic":
        return None
    if m.get("cutout_fringe"):
        return int(m.get("blamed_on_edges", 0)) + int(m.get("blamed_stipple", 0)) + int(m.get("blamed_in_fringe", 0))
    if m.get("cutout_band"):
        return int(m.get("blamed_in_band", 0))
    return 0


def _both(m: dict) -> int:
    """Pixels both engines see the object on (from its IoU in results older than ``both``)."""
    if "both" in m:
        return int(m["both"])
    iou = m["iou"] or 0.0
    return round(iou * (m["pixels_rtcore"] + m["pixels_cycles"]) / (1.0 + iou))


def needed_iou(m: dict, kind: str, iou: float | None) -> float:
    """The judged IoU an object needs (the module's rule)."""
    allowed = allowed_pixels(m, kind)
    if allowed is None:
        return ANALYTIC_IOU if iou is None else iou
    both = _both(m)
    need = both / (both + allowed) if both + allowed else 1.0
    return need if iou is None else min(iou, need)


def blame_text(m: dict) -> str:
    """``"900 where Cycles sees it and rtcore does not, ..."``: the kinds of pixels blamed on an object."""
    kinds = ((m["nearer"], "where rtcore sees it in front of what Cycles sees"),
             (m["farther"], "where Cycles sees it and rtcore does not"),
             (m["coplanar"], "where it and another object lie at the same depth and one engine sees through"))
    return ", ".join(f"{n} {text}" for n, text in kinds if n)


def coincident_text(m: dict, group: dict) -> str:
    """``"coincident with Cube.001, Parent_Object: ..."``: why a coincident object is judged by its group."""
    own = set(m.get("names") or ())
    others = [n for n in group.get("names") or () if n not in own] or [f"index {k}" for k in group["indices"]]
    share = group["shares"].get(str(m.get("index", "")), None)
    return (f"coincident with {', '.join(others)}: which one a ray reports is each engine's tie-break; judged "
            f"as their union" + ("" if share is None else
                                 f", shown on {share['rtcore']:.0%} of it by rtcore, {share['cycles']:.0%} by Cycles"))


def volume_text(m: dict, volumes) -> str:
    """``"behind a volume (Smoke): ..."``: why an object's scattered pixels (:mod:`.metrics`) are not blamed."""
    names = ", ".join(volumes or ()) or "a volume"
    return (f"behind a volume ({names}): Cycles' one sample scattered in it on {m['behind_volume']} px of it "
            f"and wrote the background there (or the volume, inside a transparent surface), rtcore draws it; "
            f"judged on the rest")


def see_through_text(m: dict) -> str:
    """``"coincident with a surface the data passes see through (Collider): ..."``: why its
    see-through ties (:mod:`.see_through_ties`) are not blamed."""
    names = ", ".join(m.get("see_through_partners") or ()) or "another object"
    return (f"coincident with a surface the data passes see through ({names}): on {m['see_through_ties']} px "
            f"Cycles went on past both, rtcore's tie-break stopped on it; not blamed there")


def judge_object(index: int, m: dict, *, iou: float | None, depth_rel: float, min_pixels: int,
                 group: dict | None = None, volumes=()) -> ObjectVerdict:
    """The verdict on one object's metrics (an entry of the result's ``objects``); ``group``: the
    figures of the coincident objects it belongs to (the result's ``coincident``), judged instead;
    ``volumes``: the names of the volumes in the view (the result's ``volumes``)."""
    kind = kind_of(m)
    pixels = max(m["pixels_rtcore"], m["pixels_cycles"])
    if group is not None and m.get("shapes"):
        m = dict(m, **{k: group[k] for k in ("iou", "judged_iou", "both", "blamed", "blamed_on_edges", "nearer",
                                             "farther", "coplanar", "depth_rel", "pixels_rtcore", "pixels_cycles")},
                 index=index)
        kind = kind_of(group)
    need = needed_iou(m, kind, iou)
    rel = m["depth_rel"]["p99"]
    verdict = ObjectVerdict(index=index, names=list(m.get("names") or []), kind=kind, pixels=pixels,
                            judged=pixels >= min_pixels, iou=m["iou"],
                            judged_iou=m["judged_iou"], needs_iou=need, depth_rel_p99=rel,
                            stochastic="" if group is None else coincident_text(m, group))
    if m.get("behind_volume"):
        verdict.stochastic = "; ".join(filter(None, (verdict.stochastic, volume_text(m, volumes))))
    if m.get("see_through_ties"):
        verdict.stochastic = "; ".join(filter(None, (verdict.stochastic, see_through_text(m))))
    if not verdict.judged:
        return verdict
    problems = verdict.problems
    if kind == "volume, not drawn" and m.get("scattered_in_it") == m["pixels_cycles"]:
        verdict.stochastic = (f"a volume inside a Transparent BSDF: Cycles writes it where its one sample "
                              f"scattered inside, {m['pixels_cycles']} px; rtcore never draws a volume")
    elif kind == "not exported" and BELOW_THRESHOLD in (m.get("skipped") or "") and \
            ((m.get("clustered") or 0.0) <= STIPPLE_CLUSTERED or
             m["pixels_cycles"] <= STIPPLE_SHARE * (m.get("footprint") or 0)):
        verdict.stochastic = (f"opacity below the alpha threshold: Cycles' one sample stops on it at random, "
                              f"{m['pixels_cycles']} scattered px")
    elif kind in ("not exported", "volume, not drawn"):
        why = f"rtcore skipped it: {m['skipped']}" if m.get("skipped") else "rtcore did not export it"
        problems.append(f"Cycles sees it on {m['pixels_cycles']} px, {why}")
    elif m["judged_iou"] is not None and m["judged_iou"] < need:
        allowed = allowed_pixels(m, kind)
        allowance = f" ({allowed} allowed)" if allowed else ""
        problems.append(f"{m['blamed']} px blamed on it{allowance}: " + blame_text(m))
    if kind == "exact" and rel is not None and rel > depth_rel:
        problems.append(f"relative depth error p99 {rel:.2e} over {depth_rel:.0e}")
    faces = m["normal_deg_faces"]["max"]
    if kind == "exact" and m.get("flat") and faces is not None and faces > NORMAL_LIMIT_DEG:
        problems.append(f"normals inside flat faces off by up to {faces:.3f} degrees (limit {NORMAL_LIMIT_DEG})")
    return verdict


def judge(result: dict, *, iou: float | None = None, depth_rel: float = DEPTH_REL,
          min_pixels: int = MIN_PIXELS) -> Verdict:
    """The per-object :class:`Verdict` on a compare result (the module's rule).

    Parameters
    ----------
    result : dict
        What :func:`.compare.compare_blend` returns (``objects``: pass index -> metrics).
    iou : float, optional
        The judged IoU every object needs instead of the defaults (an analytic
        sphere never needs more than its tessellation bound).
    depth_rel : float
        Largest 99th percentile of an exact object's relative depth error.
    min_pixels : int
        Objects smaller than this in both images are not judged.
    """
    groups = result.get("coincident") or []
    objects = [judge_object(int(k), m, iou=iou, depth_rel=depth_rel, min_pixels=min_pixels,
                            group=groups[m["coincident"]] if "coincident" in m else None,
                            volumes=result.get("volumes"))
               for k, m in result["objects"].items()]
    return Verdict(file=str(result.get("file", "")), objects=objects, iou=iou, depth_rel=depth_rel,
                   min_pixels=min_pixels, result=result)
