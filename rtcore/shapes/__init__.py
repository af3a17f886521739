"""The shapes, one module per kind (plane, sphere, quadric, box, mesh and its triangle tests, spheres, curves, instance, CSG), each a :class:`.base.Shape`."""
