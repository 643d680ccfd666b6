"""Loaders and validation checks for the public datasets in ``shared/data``.

One module per dataset; each exposes ``discover(root)`` (the units present: walks, scenes, tracks,
executions), loaders that return the project's records, and ``validate(root) -> dict`` with
``{"dataset", "units": {unit_id: metrics}, "summary"}`` (used by ``pocketnav validate``).
"""
