"""Which objects and instances camera rays see: hidden, holdout, indirect only, hidden instancers, culled.

Cycles' rules as :class:`Visibility` answers them for one export: an instance is
left out when Blender would not render it although the depsgraph lists it
(Disable in Renders, Ray Visibility > Camera, indirect-only collections, viewport
bounds and wire, Simplify > Culling: :class:`Culling`), an instancer's own geometry
follows its Show Instancer flags, and a holdout is traced with the background's pass index.
"""

from __future__ import annotations

import numpy as np

from .mesh_shapes import primitive_settings


class Visibility:
    """Visibility of one export of ``depsgraph`` as ``visibility`` (``"RENDER"`` or ``"VIEWPORT"``) sees it.

    ``report`` receives a line for each instance left out; ``materials`` (a
    :class:`.material.Materials`) says whether a material is a Holdout.
    """

    def __init__(self, depsgraph, visibility, report, materials):
        self.depsgraph = depsgraph
        self.mode = depsgraph.mode  # 'VIEWPORT' or 'RENDER'
        self.visibility = (visibility or self.mode).upper()
        self.report = report
        self.materials = materials
        self.instance_parents: set[str] = set()  # see find_instance_parents
        self.culling: Culling | None = None  # Cycles' Simplify > Culling, when some object is culled by it

    def hidden(self, inst) -> bool:
        """Whether Blender would not render this instance although the depsgraph has it."""
        obj = inst.object
        holders = self.holders(inst)
        if self.visibility == "RENDER" and self.mode == "VIEWPORT":
            # A viewport depsgraph exported as for F12: honour "Disable in Renders"
            if any(getattr(h.original, "hide_render", False) for h in holders):
                return True
        if obj.type != "LIGHT" and not all(h.visible_camera for h in holders):
            # Cycles: the object's and its instancer's ray visibility both apply
            self.report.add(obj.name, "skipped", "invisible to camera rays (Visibility > Ray Visibility > Camera): "
                            "left out, with its shadows and reflections")
            return True
        if obj.type != "LIGHT" and self.indirect_only(inst):
            # Cycles clears camera visibility of an indirect-only object, as Ray Visibility > Camera does
            if obj.type != "EMPTY":  # (an instancer's instances are named instead)
                name = f"{inst.parent.name}/{obj.name}" if inst.is_instance and inst.parent is not None else obj.name
                self.report.add(name, "skipped", "in an indirect-only collection (invisible to camera rays): "
                                "left out, with its shadows and reflections")
            return True
        if self.culling is not None and obj.type != "LIGHT" and self.culling.culled(inst):
            name = f"{inst.parent.name}/{obj.name}" if inst.is_instance and inst.parent is not None else obj.name
            self.report.add(name, "skipped", f"culled by Simplify > Culling ({self.culling.why(inst)}): left out, "
                            "as Cycles leaves it out")
            return True
        if self.visibility == "VIEWPORT" and getattr(obj, "display_type", "TEXTURED") in ("BOUNDS", "WIRE"):
            # Rendered viewport does not draw objects displayed as bounds or wire (Boolean cutters)
            self.report.add(obj.name, "skipped", f"displayed as {obj.display_type.lower()} in the viewport")
            return True
        return False

    def holders(self, inst) -> list:
        """The object and, for an instance, its instancer (whose flags apply to it too)."""
        return [inst.object] + ([inst.parent] if inst.is_instance and inst.parent is not None else [])

    def held_out(self, inst) -> bool:
        """Whether the instance is a holdout object (``is_holdout``, or its own or its
        instancer's collection is a holdout in the view layer)."""
        layer = self.depsgraph.view_layer
        return any(h.is_holdout or h.original.holdout_get(view_layer=layer) for h in self.holders(inst))

    def indirect_only(self, inst) -> bool:
        """Whether the instance is in an indirect-only collection of the view layer.

        Cycles (``BlenderSync::sync_object``) asks the instancer for an instance,
        the object itself otherwise, and a holdout is never indirect-only.
        """
        holder = inst.parent if inst.is_instance and inst.parent is not None else inst.object
        test = getattr(getattr(holder, "original", holder), "indirect_only_get", None)
        if test is None or self.held_out(inst):  # (Object.indirect_only_get: bpy 2.91 and later)
            return False
        return bool(test(view_layer=self.depsgraph.view_layer))

    def pass_index(self, inst, materials=()) -> int:
        """The instance's IndexOB value: its object's pass index, 0 (the background's) for a holdout.

        Cycles writes a holdout object (``is_holdout``, or in a holdout collection of the
        view layer, its own or its instancer's) to the data passes as background while it
        hides what lies behind it (measured: IndexOB 0, Depth 1e10 there); and so a surface
        whose material is a Holdout (its Holdout weight is 1, :mod:`.material.opacity`): ``materials`` are those of
        the faces placed (every one must be a Holdout).
        """
        obj = inst.object
        if self.held_out(inst):
            self.report.add(obj.name, "approximated", "holdout: traced with pass index 0 (the background's), "
                            "hiding what is behind it; its depth and normal are written where Cycles writes the background")
            return 0
        materials = [m for m in materials if m is not None]
        if materials and all(self.holdout_material(m) for m in materials):
            names = ", ".join(sorted({m.name for m in materials}))
            self.report.add(obj.name, "approximated", f"material {names} is a Holdout: traced with pass index 0 (the "
                            "background's), hiding what is behind it; its depth and normal are written where Cycles "
                            "writes the background")
            return 0
        if any(self.holdout_material(m) for m in materials):
            self.report.add(obj.name, "approximated", "some of its materials are Holdouts, but it is traced whole "
                            f"({primitive_settings(obj)[0].lower()} primitive or Boolean CSG): not held out")
        return int(obj.pass_index)

    def holdout_material(self, material) -> bool:
        """Whether ``material``'s surface is a Holdout everywhere (read once per material)."""
        return self.materials.read(material).holdout == 1.0

    # -- instancers -----------------------------------------------------------------------

    def shows_self(self, inst) -> bool:
        """Whether the instance's own geometry is rendered (``show_self``, as Cycles reads it).

        A viewport depsgraph answers for the viewport's "Show Instancer" flag;
        exported as for F12 it must answer for the render's: an instancer (particle
        emitter, vertex/face/collection instancer, geometry with instances)
        hides itself when ``show_instancer_for_render`` is off.
        """
        if not (self.visibility == "RENDER" and self.mode == "VIEWPORT"):
            return inst.show_self
        obj = inst.object
        viewport, render = obj.show_instancer_for_viewport, obj.show_instancer_for_render
        if viewport == render:
            return inst.show_self
        # Hidden for the viewport only: shown in renders (instancer or not); the other way round: hidden if an instancer
        return render or not self.is_instancer(obj)

    def is_instancer(self, obj) -> bool:
        """Whether Blender hides ``obj`` itself under its "Show Instancer" flags
        (``BKE_object_visibility``: particle systems, instancing, instances in its geometry)."""
        return bool(len(obj.particle_systems)) or bool(obj.is_instancer) or obj.original.name in self.instance_parents

    def find_instance_parents(self) -> set[str]:
        """Original names of the objects that instance others in this depsgraph, when the
        Show Instancer flags matter (a viewport depsgraph exported as for F12), else empty."""
        if not (self.visibility == "RENDER" and self.mode == "VIEWPORT"):
            return set()
        if all(o.show_instancer_for_viewport == o.show_instancer_for_render for o in self.depsgraph.objects):
            return set()
        return {i.parent.original.name for i in self.depsgraph.object_instances if i.is_instance and i.parent is not None}


class Culling:
    """Cycles' Simplify > Culling (``BlenderObjectCulling``, ``blender/object_cull.cpp``) for one render.

    With Simplify on, a perspective or orthographic camera and one view, an object whose Object >
    Visibility > Culling flags ask for it is left out (with its shadows and reflections) when its
    evaluated bounding box in the world lies outside the camera's view by more than the camera
    margin (NDC units) and/or farther from the camera than the distance margin: both tests when both
    apply to it, the one that does otherwise. ``camera`` is the export's (:class:`rtcore.Camera`).
    A box that lies partly behind a perspective camera is counted in view (Cycles mirrors its
    corners there; measured rtcore's rule only on boxes in front or wholly behind).
    """

    def __init__(self, scene, camera):
        settings = getattr(scene, "cycles", None)
        on = bool(scene.render.use_simplify) and settings is not None and camera is not None \
            and not getattr(camera, "panoramic", False) and not scene.render.use_multiview
        self.camera = camera
        self.camera_cull = on and bool(settings.use_camera_cull)
        self.camera_margin = float(settings.camera_cull_margin) if on else 0.0
        self.distance_margin = float(settings.distance_cull_margin) if on else 0.0
        self.distance_cull = on and bool(settings.use_distance_cull) and self.distance_margin != 0.0

    def applies(self, obj) -> tuple[bool, bool]:
        """Whether the camera test and the distance test apply to ``obj`` (its own flags)."""
        flags = getattr(obj, "cycles", None)
        return (self.camera_cull and bool(getattr(flags, "use_camera_cull", False)),
                self.distance_cull and bool(getattr(flags, "use_distance_cull", False)))

    def used_by(self, objects) -> bool:
        """Whether any of ``objects`` may be culled."""
        return (self.camera_cull or self.distance_cull) and any(any(self.applies(o)) for o in objects)

    def culled(self, inst) -> bool:
        """Whether Cycles leaves the instance out (its object's box at its world matrix)."""
        camera_test, distance_test = self.applies(inst.object)
        if not (camera_test or distance_test):
            return False
        corners = self.corners(inst)
        out_of_view = camera_test and self.out_of_view(corners)
        too_far = distance_test and self.too_far(corners)
        return (out_of_view and too_far) or (out_of_view and not distance_test) or (too_far and not camera_test)

    def why(self, inst) -> str:
        camera_test, distance_test = self.applies(inst.object)
        return " and ".join(filter(None, ("outside the camera's view" if camera_test else "",
                                          f"farther than {self.distance_margin:g} from the camera"
                                          if distance_test else "")))

    @staticmethod
    def corners(inst) -> np.ndarray:
        """(8, 3) world corners of the instance's object's evaluated bounding box."""
        box = np.array([tuple(c) for c in inst.object.bound_box], dtype=np.float64).reshape(8, 3)
        matrix = np.array(inst.matrix_world, dtype=np.float64)
        return box @ matrix[:3, :3].T + matrix[:3, 3]

    def too_far(self, corners: np.ndarray) -> bool:
        """Cycles' ``test_distance``: the box's nearest point farther than the distance margin."""
        eye = np.asarray(self.camera.Loc, dtype=np.float64)
        nearest = np.clip(eye, corners.min(axis=0), corners.max(axis=0))
        return float(((eye - nearest) ** 2).sum()) > self.distance_margin ** 2

    def out_of_view(self, corners: np.ndarray) -> bool:
        """Cycles' ``test_camera``: the box's screen bounds (NDC, 0 to 1) wholly outside the view by
        more than the camera margin, or every corner behind the camera."""
        camera = self.camera
        depth = (corners - camera.Loc) @ np.asarray(camera.Dir, dtype=np.float64)
        if not camera.orthographic and (depth < 0).all():
            return True
        if not camera.orthographic and (depth <= 0).any():
            return False
        screen = camera.raster(corners)
        x, y = screen[:, 0] / camera.width, 1.0 - screen[:, 1] / camera.height
        m = self.camera_margin
        return bool(x.min() >= 1.0 + m or y.min() >= 1.0 + m or x.max() <= -m or y.max() <= -m)
