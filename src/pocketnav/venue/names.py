"""The venue methods' names (:mod:`pocketnav.venue.track` describes each), in a module of their own
so that the CLI's ``--method`` help and check read them without importing the venue's modules
(~0.05 s of a warm ``pocketnav track`` that does not use a venue, ``docs/first_run.md``)."""

METHODS = ("pdr", "pdr-hde", "knn", "wls", "fused", "fused-rts", "pf")
"""Every venue method, in the order the outputs list them."""

CAUSAL = ("pdr", "pdr-hde", "knn", "wls", "fused")
"""The causal methods: :data:`METHODS` but ``fused-rts`` (smoothed offline) and ``pf``."""
