"""Fusion: the paper's EKF and the five methods (``imu``, ``wls-phone``, ``ekf-phone``,
``wls-smart``, ``ekf-smart``). See :mod:`pocketnav.fusion.ekf` for the model and
:mod:`pocketnav.fusion.methods` for the methods."""

from pocketnav.fusion.ekf import Ekf, EkfConfig, EkfRun, measurement_arrays, run_ekf
from pocketnav.fusion.methods import METHODS, run_method, run_methods

__all__ = ["Ekf", "EkfConfig", "EkfRun", "measurement_arrays", "run_ekf", "METHODS", "run_method",
           "run_methods"]
