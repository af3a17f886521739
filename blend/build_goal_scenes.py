"""Build the scenes of issue 20's path-mode goals with bpy, deterministically.

Run from the repository root::

    .venv/bin/python blend/build_goal_scenes.py              # every goal scene
    .venv/bin/python blend/build_goal_scenes.py goal_cornell  # only some

Each scene (``GOALS``) is made for path tracing: light that bounces. They are small
(64 x 64 or 64 x 48 pixels) so that Cycles at 4096 samples and rtcore's path mode at
1024 render in minutes (``bench/path_goals.py``). Every object has its own pass index
(the verdict of ``rtcore compare --combined`` names objects by IndexOB). Materials are
Principled BSDFs at Blender's defaults except the inputs named. The spheres' world is an
Environment Texture (a packed sky image), the others' a constant colour; the Cornell box's
area light is hidden from the camera (as first built, when rtcore did not draw lights).
Helpers come from :mod:`build_scenes` (the other scenes of blend/).
"""

from __future__ import annotations

import math
import sys
from pathlib import Path

import bpy

sys.path.insert(0, str(Path(__file__).resolve().parent))
import build_scenes as b  # noqa: E402  (blend/ is not a package)

#: Scene name -> (what it checks, builder). Filled by @goal.
GOALS: dict[str, tuple[str, object]] = {}


def goal(description):
    def register(fn):
        GOALS[fn.__name__] = (description, fn)
        return fn
    return register


def world_colour(scene, rgb, strength=1.0):
    """The world's Background node set to ``rgb`` x ``strength`` (nodes in 4.x and 5.x alike)."""
    world = scene.world
    if bpy.app.version < (5, 0, 0):
        world.use_nodes = True
    background = next(n for n in world.node_tree.nodes if n.type == "BACKGROUND")
    background.inputs["Color"].default_value = (*rgb, 1.0)
    background.inputs["Strength"].default_value = strength
    world.color = rgb


def world_texture(scene, strength=1.0, width=128, height=64):
    """An Environment Texture world (equirectangular, packed): a sky blue at the zenith, pale at
    the horizon, a warm glow towards -Y and a darker ground below the horizon."""
    import numpy as np

    u = (np.arange(width) + 0.5) / width
    v = (np.arange(height) + 0.5) / height  # 0 at the bottom (nadir), 1 at the top (zenith)
    U, V = np.meshgrid(u, v)
    up = np.clip((V - 0.5) * 2, 0, 1)
    glow = np.exp(-((U - 0.75) ** 2) / 0.01) * np.exp(-(up ** 2) / 0.05)
    sky = np.stack([0.9 - 0.6 * up + 0.8 * glow, 0.95 - 0.45 * up + 0.5 * glow, 1.0 - 0.1 * up + 0.1 * glow], -1)
    ground = np.broadcast_to((0.25, 0.22, 0.2), sky.shape)
    rgb = np.where((V < 0.5)[..., None], ground, sky)
    image = bpy.data.images.new("Sky", width, height, float_buffer=True)
    image.pixels.foreach_set(np.concatenate([rgb, np.ones_like(U)[..., None]], -1).astype(np.float32).ravel())
    image.update()
    image.pack()
    world = scene.world
    if bpy.app.version < (5, 0, 0):
        world.use_nodes = True
    tree = world.node_tree
    background = next(n for n in tree.nodes if n.type == "BACKGROUND")
    env = tree.nodes.new("ShaderNodeTexEnvironment")
    env.image, env.projection, env.interpolation = image, "EQUIRECTANGULAR", "Linear"
    tree.links.new(env.outputs["Color"], background.inputs["Color"])
    background.inputs["Strength"].default_value = strength


def wall(index, name, size, location, rotation, mat, scale=(1, 1, 1)):
    """A plane ``size`` wide (scaled) with its own pass index and material."""
    return b.assign(index(b.plane(name, size=size, location=location, rotation=rotation, scale=scale)), mat)


@goal("Cornell box: red and green walls, two boxes, an area light under the ceiling (hidden from the camera)")
def goal_cornell():
    scene, index = b.new_scene(64, 64, world=(0.0, 0.0, 0.0))
    world_colour(scene, (0.0, 0.0, 0.0))
    b.add_camera((0.0, -3.9, 1.0), (0.0, 0.0, 1.0), lens=35.0)
    white = b.material("White", (0.73, 0.73, 0.73), roughness=1.0)
    red = b.material("Red", (0.63, 0.065, 0.05), roughness=1.0)
    green = b.material("Green", (0.14, 0.45, 0.09), roughness=1.0)
    wall(index, "Floor", 2.0, (0, 0, 0), (0, 0, 0), white)
    wall(index, "Ceiling", 2.0, (0, 0, 2), (180, 0, 0), white)
    wall(index, "Back", 2.0, (0, 1, 1), (90, 0, 0), white)
    wall(index, "Left", 2.0, (-1, 0, 1), (0, 90, 0), red)
    wall(index, "Right", 2.0, (1, 0, 1), (0, -90, 0), green)
    b.assign(index(b.cube("Tall", size=1.0, location=(-0.33, 0.3, 0.6), rotation=(0, 0, 18), scale=(0.55, 0.55, 1.2))),
             white)
    b.assign(index(b.cube("Short", size=0.6, location=(0.35, -0.3, 0.3), rotation=(0, 0, -17))), white)
    lamp = b.light("Lamp", "AREA", (0.0, 0.0, 1.98), 25.0, target=(0.0, 0.0, 0.0), size=0.5,
                   color=(1.0, 0.85, 0.6))
    lamp.visible_camera = False


@goal("a glossy and a metallic sphere over a floor under a world texture (a packed sky image) and a sun")
def goal_spheres():
    scene, index = b.new_scene(64, 48)
    world_texture(scene, 1.0)
    b.add_camera((0.0, -6.0, 1.6), (0.0, 0.0, 0.7), lens=40.0)
    b.assign(b.floor(index, size=30.0), b.material("Floor", (0.5, 0.5, 0.5), roughness=0.7))
    glossy = b.material("Glossy", (0.7, 0.15, 0.1), roughness=0.15)
    metal = b.material("Gold", (0.95, 0.7, 0.3), metallic=1.0, roughness=0.3)
    b.assign(index(b.uv_sphere("GlossyBall", 48, 24, radius=0.8, location=(-1.0, 0.0, 0.81))), glossy)
    b.assign(index(b.uv_sphere("MetalBall", 48, 24, radius=0.8, location=(1.0, 0.3, 0.81))), metal)
    b.light("Sun", "SUN", (3, -2, 6), 2.0, target=(0, 0, 0))
    bpy.data.lights["Sun"].angle = math.radians(5.0)


@goal("a glass ball and a glass cube on a wooden table over a floor, a sun and a sky-coloured world")
def goal_glass():
    scene, index = b.new_scene(64, 48)
    world_colour(scene, (0.5, 0.6, 0.8), 1.0)
    b.add_camera((0.0, -4.5, 2.4), (0.0, 0.0, 0.9), lens=40.0)
    b.assign(b.floor(index, size=30.0), b.material("Floor", (0.45, 0.45, 0.42), roughness=0.8))
    wood = b.material("Wood", (0.45, 0.25, 0.12), roughness=0.5)
    b.assign(index(b.cube("TableTop", size=1.0, location=(0, 0, 0.75), scale=(2.4, 1.4, 0.08))), wood)
    for k, (x, y) in enumerate(((-1.05, -0.55), (1.05, -0.55), (-1.05, 0.55), (1.05, 0.55))):
        b.assign(index(b.cube(f"Leg{k}", size=1.0, location=(x, y, 0.355), scale=(0.1, 0.1, 0.71))), wood)
    glass = b.material("Glass", (1.0, 1.0, 1.0), roughness=0.0, transmission=1.0, ior=1.45)
    b.assign(index(b.uv_sphere("GlassBall", 48, 24, radius=0.35, location=(-0.45, 0.0, 1.141))), glass)
    b.assign(index(b.cube("GlassCube", size=0.5, location=(0.55, 0.1, 1.041), rotation=(0, 0, 30))), glass)
    b.light("Sun", "SUN", (2, -3, 6), 2.5, target=(0, 0, 0))
    bpy.data.lights["Sun"].angle = math.radians(3.0)


@goal("an interior lit through a window: a room with an opening, a sun and the sky's colour through it")
def goal_interior():
    scene, index = b.new_scene(64, 48)
    world_colour(scene, (0.5, 0.65, 1.0), 1.5)
    b.add_camera((1.6, -1.6, 1.3), (-0.6, 0.8, 0.9), lens=24.0)
    plaster = b.material("Plaster", (0.75, 0.72, 0.68), roughness=0.9)
    wood = b.material("Floorboards", (0.5, 0.33, 0.2), roughness=0.6)
    wall(index, "Floor", 4.0, (0, 0, 0), (0, 0, 0), wood)
    wall(index, "Ceiling", 4.0, (0, 0, 2.6), (180, 0, 0), plaster)
    wall(index, "Back", 4.0, (0, 2, 1.3), (90, 0, 0), plaster, scale=(1, 0.65, 1))
    wall(index, "Front", 4.0, (0, -2, 1.3), (-90, 0, 0), plaster, scale=(1, 0.65, 1))
    wall(index, "Right", 4.0, (2, 0, 1.3), (0, -90, 0), plaster, scale=(0.65, 1, 1))
    # The left wall (x = -2) with a window 1.2 wide and 1.0 high: four panels around the opening
    for name, y, z, sy, sz in (("WallBelow", 0.0, 0.45, 4.0, 0.9), ("WallAbove", 0.0, 2.25, 4.0, 0.7),
                               ("WallLeft", -1.3, 1.4, 1.4, 1.0), ("WallRight", 1.3, 1.4, 1.4, 1.0)):
        wall(index, name, 1.0, (-2, y, z), (0, 90, 0), plaster, scale=(sz, sy, 1))
    b.assign(index(b.cube("Table", size=1.0, location=(-0.3, 0.6, 0.4), scale=(1.0, 0.7, 0.8))),
             b.material("Table", (0.3, 0.45, 0.6), roughness=0.5))
    b.assign(index(b.uv_sphere("Ball", 32, 16, radius=0.3, location=(0.6, -0.2, 0.301))),
             b.material("Ball", (0.8, 0.6, 0.2), roughness=0.4))
    b.light("Sun", "SUN", (-6, -1.5, 4.0), 4.0, target=(0, 0.5, 0))
    bpy.data.lights["Sun"].angle = math.radians(2.0)


def main(argv: list[str]) -> int:
    names = argv or list(GOALS)
    unknown = [n for n in names if n not in GOALS]
    if unknown:
        print(f"build_goal_scenes: unknown scene(s) {', '.join(unknown)}; known: {', '.join(GOALS)}", file=sys.stderr)
        return 2
    for name in names:
        description, build = GOALS[name]
        build()
        path = b.save(name)
        print(f"{path.relative_to(b.HERE.parent)}: {description}")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
