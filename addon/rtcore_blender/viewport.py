"""The rendered viewport: which objects changed, re-export, draw.

:func:`plan_updates` decides from ``depsgraph.updates`` what must be
exported again; it reads only plain attributes (``id.id_type``, ``id.name``,
``is_updated_geometry``, ``is_updated_transform``, ``is_updated_shading``), so
it is tested headless. :class:`ViewportSession` keeps the shapes between
updates (an :class:`~.exporter.ShapeCache`): an update re-reads only the
geometry of the objects whose geometry changed, and re-walks the instances
(matrices, lights, materials, world), which is cheap. Drawing needs a GPU
context (``gpu`` is imported lazily, only in :meth:`ViewportSession.draw`).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from . import exporter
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


class ViewportSession:
    """The state of one rendered viewport between updates."""

    def __init__(self):
        self.cache = exporter.ShapeCache()
        self.scene = None
        self.report = None
        self.last_plan = None
        self.rebuilt = 0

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
        self.last_plan = plan
        return plan

    def draw(self, engine, context, depsgraph):
        """Cast the viewport at 1/N resolution and draw it (needs a GPU context)."""
        import gpu  # noqa: F401  (lazily: absent in background mode)
        from gpu_extras.presets import draw_texture_2d

        region = context.region
        scale = max(1, int(depsgraph.scene.rtcore.viewport_scale))
        w, h = max(1, region.width // scale), max(1, region.height // scale)
        camera = view_camera(context.region_data, w, h)
        from .engine import trace_options

        images = rtcore.render(self.scene, camera, passes=("combined",), options=trace_options(depsgraph.scene.rtcore))
        pixels = np.ascontiguousarray(images["combined"][::-1], dtype=np.float32).ravel()
        buffer = gpu.types.Buffer("FLOAT", len(pixels), pixels)
        texture = gpu.types.GPUTexture((w, h), format="RGBA16F", data=buffer)
        gpu.state.blend_set("ALPHA_PREMULT")
        engine.bind_display_space_shader(depsgraph.scene)
        draw_texture_2d(texture, (0, 0), region.width, region.height)
        engine.unbind_display_space_shader()
        gpu.state.blend_set("NONE")
