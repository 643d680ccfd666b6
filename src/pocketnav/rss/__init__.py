"""RSS processing block: path-loss model, two-receiver GMM ranging, WLS multilateration, calibration.

See ``docs/rss.md`` and SPEC "2. RSS processing" (Correa et al. 2016, Sec. 2.2-2.3).
"""

from pocketnav.rss.pathloss import PathLossModel

__all__ = ["PathLossModel"]
