"""The deployment planner: accuracy maps of a transmitter layout and where to add transmitters.

``docs/planner.md``; the model is in :mod:`pocketnav.plan.bounds`, what is read from a scenario or
a venue in :mod:`pocketnav.plan.building`, the search in :mod:`pocketnav.plan.placement`.
"""
