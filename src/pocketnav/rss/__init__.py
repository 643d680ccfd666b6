"""RSS processing block: path-loss model, two-receiver GMM ranging, WLS multilateration, ranges.

- :mod:`pocketnav.rss.pathloss`: :class:`PathLossModel` (log-distance model, fit and inversion);
- :mod:`pocketnav.rss.pairing`: per-epoch observations paired into the paper's cases A/B/C;
- :mod:`pocketnav.rss.gmm`: :class:`GmmRanging`, the per-case Gaussian mixture over (RSS, distance);
- :mod:`pocketnav.rss.wls`: the compiled Levenberg-Marquardt WLS kernel (:func:`wls`, :func:`wls_csr`);
- :mod:`pocketnav.rss.models`: :class:`RssModels`, the fitted models of a positioning model;
- :mod:`pocketnav.rss.ranges`: :func:`epoch_ranges`, the ranges per epoch of the tightly-coupled filter;
- :mod:`pocketnav.rss.fixes`: :func:`wls_fixes` (methods ``wls-phone``, ``wls-smart``, ``wls-phone-gmm``,
  ``wls-smart-pl``).

Fitting the models on survey walks is :func:`pocketnav.calibration.calibrate` (it needs the
reference positions, a layer above).

Estimators follow scikit-learn's ``fit(X, y)`` order: the measurements first, what they estimate
second, i.e. ``PathLossModel().fit(rss_dbm, d_m)`` and ``GmmRanging().fit(rss_dbm, d_m)`` (RSS in
dBm, the true distances in m). Swapped arguments fail loudly rather than fitting nonsense: RSS in
dBm is negative and both fits refuse negative distances.

See ``docs/rss.md`` and SPEC "2. RSS processing" (Correa et al. 2016, Sec. 2.2-2.4).
"""

from pocketnav.rss.fixes import METHODS, WlsConfig, estimate_ranges, wls_fixes, wls_result
from pocketnav.rss.gmm import GmmRanging, select_feature
from pocketnav.rss.models import RssModels
from pocketnav.rss.pairing import CASE_A, CASE_B, CASE_C, CASES, Observations, pair_observations
from pocketnav.rss.pathloss import PathLossModel
from pocketnav.rss.wls import WlsResult, wls, wls_csr

__all__ = [
    "PathLossModel", "GmmRanging", "select_feature", "Observations", "pair_observations",
    "CASE_A", "CASE_B", "CASE_C", "CASES", "wls", "wls_csr", "WlsResult", "RssModels", "WlsConfig", "METHODS", "estimate_ranges", "wls_fixes",
    "wls_result",
]
