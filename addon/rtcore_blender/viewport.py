"""The rendered viewport: which objects changed, re-export, render, draw.

:func:`plan_updates` decides from ``depsgraph.updates`` what must be
exported again; it reads only plain attributes (``id.id_type``, ``id.name``,
``is_updated_geometry``, ``is_updated_transform``, ``is_updated_shading``), so
it is tested headless. :class:`ViewportSession` keeps the shapes between
updates (an :class:`~.exporter.ShapeCache`): an update re-reads only the
geometry of the objects whose geometry changed, and re-walks the instances
(matrices, lights, materials, world), which is cheap.

The work is split as in Cycles' add-on: ``view_update`` exports and renders
(:meth:`ViewportSession.update`, :meth:`ViewportSession.render_view`), and
``view_draw`` only draws the image made last (:meth:`ViewportSession.draw`).
The image is cached by its :func:`view_key` (view and projection matrices,
size, settings, export generation): when the view moved since, ``view_draw``
draws the old image and asks for an update (``RenderEngine.tag_update``).
Drawing needs a GPU context (``gpu`` is imported lazily, only in
:func:`draw_pixels`).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from . import exporter
from .settings import trace_options, viewport_settings, viewport_scale
from .core import rtcore

#: ID types whose change needs the scene re-walked but no geometry re-read.
SHADING_TYPES = {"MATERIAL", "WORLD", "LIGHT", "NODETREE", "TEXTURE", "IMAGE"}


@dataclass
class UpdatePlan:
    """What one depsgraph update asks for."""

    geometry: set = field(default_factory=set)  # object names whose shapes are stale
    transforms: set = field(default_factory=set)  # object names that only moved
    shading: bool = False  # materials, lights or world changed
    rewalk: bool = False  # anything changed: walk the instances again

    @property
    def empty(self) -> bool:
        return not self.rewalk


def plan_updates(updates) -> UpdatePlan:
    """Read ``depsgraph.updates`` into an :class:`UpdatePlan`.

    An object's geometry update (modifier, edit, Boolean operand moved) makes
    its shape stale; a transform update only moves its instances; a change of
    a mesh datablock makes stale every object named in the same update list
    (Blender sends the users' object updates with it).
    """
    plan = UpdatePlan()
    for update in updates:
        ident = update.id
        id_type = getattr(ident, "id_type", "")
        plan.rewalk = True
        if id_type == "OBJECT":
            if update.is_updated_geometry:
                plan.geometry.add(ident.name)
            elif update.is_updated_transform:
                plan.transforms.add(ident.name)
            if update.is_updated_shading:
                plan.shading = True
        elif id_type in SHADING_TYPES:
            plan.shading = True
    plan.transforms -= plan.geometry
    return plan


def view_camera(region_data, width: int, height: int) -> rtcore.Camera:
    """The viewport's camera from its view and projection matrices."""
    world_from_view = np.linalg.inv(np.array(region_data.view_matrix, dtype=np.float64))
    P = np.array(region_data.window_matrix, dtype=np.float64)
    Right = world_from_view[:3, 0] / np.linalg.norm(world_from_view[:3, 0])
    Up = world_from_view[:3, 1] / np.linalg.norm(world_from_view[:3, 1])
    Dir = -world_from_view[:3, 2] / np.linalg.norm(world_from_view[:3, 2])
    ortho = not region_data.is_perspective
    # Plane at distance 1: x = (x_ndc ± P02)/P00 (perspective), (x_ndc − P03)/P00 (orthographic)
    shift = (-P[0, 3] / P[0, 0], -P[1, 3] / P[1, 1]) if ortho else (P[0, 2] / P[0, 0], P[1, 2] / P[1, 1])
    return rtcore.Camera(
        Loc=world_from_view[:3, 3],
        Dir=Dir,
        Right=Right,
        Up=Up,
        ProjDist=1.0,
        Wp=2.0 / P[0, 0],
        Hp=2.0 / P[1, 1],
        width=width,
        height=height,
        orthographic=ortho,
        shift=shift,
        clip_start=0.0 if ortho else 1e-3,
    )


def view_key(region, region_data, settings) -> tuple:
    """What the viewport's picture depends on besides the scene: the view and
    projection matrices, the region's size and the settings that change it.

    Computed the same way in ``view_update`` and ``view_draw`` from the same
    region, so equal keys mean the image drawn is the image of this view.
    """
    return (
        tuple(tuple(row) for row in region_data.view_matrix),
        tuple(tuple(row) for row in region_data.window_matrix),
        bool(region_data.is_perspective),
        int(region.width),
        int(region.height),
        viewport_settings(settings),
    )


def image_size(region, settings) -> tuple[int, int]:
    """``(w, h)`` pixels the viewport renders: the region at 1/N (Viewport Pixel Size)."""
    scale = viewport_scale(settings)
    return max(1, region.width // scale), max(1, region.height // scale)


@dataclass
class ViewImage:
    """One rendered view: RGBA rows from the bottom, flat, and what it shows."""

    key: tuple  # view_key(...) + (export generation,)
    width: int
    height: int
    pixels: np.ndarray  # (width * height * 4,) float32


class ViewportSession:
    """The state of one rendered viewport between updates."""

    def __init__(self):
        self.cache = exporter.ShapeCache()
        self.scene = None
        self.report = None
        self.last_plan = None
        self.rebuilt = 0
        self.generation = 0  # exports so far: part of the image key
        self.image: ViewImage | None = None
        self.renders = 0  # images rendered so far (view_draw must never add one)
        self._texture = None  # (image key, GPU texture) of the image drawn last

    def update(self, depsgraph) -> UpdatePlan:
        """Re-export what ``depsgraph.updates`` says changed (everything the first time)."""
        plan = plan_updates(depsgraph.updates)
        if self.scene is not None and plan.empty:
            self.last_plan = plan
            return plan
        self.cache.invalidate(plan.geometry)
        before = self.cache.built
        self.scene, _, self.report = exporter.export_scene(depsgraph, cache=self.cache, visibility="VIEWPORT")
        self.rebuilt = self.cache.built - before
        self.generation += 1
        self.last_plan = plan
        return plan

    def image_key(self, region, region_data, settings) -> tuple:
        return view_key(region, region_data, settings) + (self.generation,)

    def render_view(self, region, region_data, settings) -> bool:
        """Render the view into :attr:`image` unless the cached image already shows it.

        Returns whether it rendered. Called from ``view_update`` only.
        """
        key = self.image_key(region, region_data, settings)
        if self.scene is None or (self.image is not None and self.image.key == key):
            return False
        w, h = image_size(region, settings)
        camera = view_camera(region_data, w, h)
        images = rtcore.render(self.scene, camera, passes=("combined",), options=trace_options(settings))
        # Blender's textures start at the bottom row
        pixels = np.ascontiguousarray(images["combined"][::-1], dtype=np.float32).ravel()
        self.image = ViewImage(key, w, h, pixels)
        self.renders += 1
        return True

    def draw(self, engine, region, region_data, scene) -> bool:
        """Draw the last image over the region (no rendering here).

        Returns whether the image is stale (the view, size or settings changed
        since it was rendered, or there is none yet): the engine then asks
        for a ``view_update``.
        """
        if self.image is None:
            return True
        stale = self.image.key != self.image_key(region, region_data, scene.rtcore)
        if self._texture is None or self._texture[0] != self.image.key:
            self._texture = (self.image.key, make_texture(self.image))
        draw_pixels(engine, scene, self._texture[1], region.width, region.height)
        return stale


def make_texture(image: ViewImage):
    """A GPU texture of ``image`` (needs a GPU context)."""
    import gpu  # lazily: absent in background mode

    buffer = gpu.types.Buffer("FLOAT", len(image.pixels), image.pixels)
    return gpu.types.GPUTexture((image.width, image.height), format="RGBA16F", data=buffer)


def draw_pixels(engine, scene, texture, width: int, height: int) -> None:
    """Draw ``texture`` stretched over the region through the display-space shader."""
    import gpu
    from gpu_extras.presets import draw_texture_2d

    gpu.state.blend_set("ALPHA_PREMULT")
    engine.bind_display_space_shader(scene)
    draw_texture_2d(texture, (0, 0), width, height)
    engine.unbind_display_space_shader()
    gpu.state.blend_set("NONE")
