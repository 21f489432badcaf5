"""causalnav.data: expert episodes on disk (Zarr v3), training windows, collection.

Import the submodules directly (``causalnav.data.schema``, ``.store``, ``.windows``, ``.collect``);
this package imports nothing heavy.
"""
