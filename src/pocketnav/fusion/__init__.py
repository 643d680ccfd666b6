"""Fusion: the filters and the smoother, and the method table that names them.

- :mod:`pocketnav.fusion.config`: every filter's configuration and :class:`FusionConfig`;
- :mod:`pocketnav.fusion.ekf`: the paper's EKF; :mod:`~pocketnav.fusion.ekf_hb`: its heading-bias
  variant; :mod:`~pocketnav.fusion.ekf_tc`: the tightly-coupled EKF;
  :mod:`~pocketnav.fusion.smoother`: RTS smoothing; ``_kernels``: their compiled kernels;
- :mod:`pocketnav.fusion.methods`: the method table (:class:`MethodSpec`) and running methods;
- :mod:`pocketnav.fusion.filterpy_models`: the filterpy references the tests and benchmarks
  check the compiled filters against.

No evaluation, tuning or file I/O here: those are :mod:`pocketnav.metrics`,
:mod:`pocketnav.tuning` and :mod:`pocketnav.pipeline`."""

from pocketnav.fusion.config import EkfConfig, FusionConfig, TcEkfConfig
from pocketnav.fusion.ekf import Ekf, EkfRun, measurement_arrays, run_ekf
from pocketnav.fusion.methods import (
           METHODS,
           TABLE,
           MethodSpec,
           method_spec,
           run_method,
           run_methods,
)

__all__ = ["Ekf", "EkfConfig", "EkfRun", "FusionConfig", "METHODS", "MethodSpec", "TABLE", "TcEkfConfig",
           "measurement_arrays", "method_spec", "run_ekf", "run_method", "run_methods"]
