"""The primitives, one module per kind (plane, sphere, quadric, box, mesh and its triangle tests, spheres, curves), each a :class:`.base.Shape`."""
