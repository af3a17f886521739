"""rtcore: the lecture "Ray tracing. Introduction" as a pure-NumPy ray tracer."""

__version__ = "0.1.0"
