"""The numba kernels. They are all decorated here, at once, inside the cache folder keyed by their
source (dem/kernels/compile_cache.py), so that no kernel is ever loaded from a cache compiled
against another version of a file it depends on."""
from dem.kernels.compile_cache import keyed_cache

with keyed_cache():
    from dem.kernels import energy, forces, laws, mesh, neighbors, rigid  # noqa: F401
