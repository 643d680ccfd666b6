"""Fusion: the paper's EKF and the five methods (``imu``, ``wls-phone``, ``ekf-phone``,
``wls-smart``, ``ekf-smart``). See :mod:`pocketnav.fusion.ekf` for the model."""

from pocketnav.fusion.ekf import Ekf, EkfConfig, EkfRun, measurement_arrays, run_ekf

__all__ = ["Ekf", "EkfConfig", "EkfRun", "measurement_arrays", "run_ekf"]
