"""Which objects and instances camera rays see: hidden, holdout, indirect only, hidden instancers.

Cycles' rules as :class:`Visibility` answers them for one export: an instance is
left out when Blender would not render it although the depsgraph lists it
(Disable in Renders, Ray Visibility > Camera, indirect-only collections, viewport
bounds and wire), an instancer's own geometry follows its Show Instancer flags,
and a holdout is traced with the background's pass index.
"""

from __future__ import annotations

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
