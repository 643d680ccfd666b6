"""IMU processing block: thigh attitude, pocket placement, steps, step length and PDR track.

Public API (see ``docs/imu.md``):

- :class:`StepModel`, :class:`ImuConfig` (:mod:`pocketnav.imu.config`);
- :func:`run_imu` -> :class:`ImuResult` (``.attitude``, ``.steps``, ``.track``,
  ``.speed_heading(t_epoch_s)``, ``.position_at(t_s)``), :func:`start_pose_of`
  (:mod:`pocketnav.imu.pdr`);
- :func:`fit_step_model`, :func:`fit_step_model_report` (:mod:`pocketnav.imu.step_model`);
- :func:`estimate_placement`, :func:`to_thigh` (:mod:`pocketnav.imu.placement`);
- :func:`detect_cycles`, :func:`cycles_to_steps` (:mod:`pocketnav.imu.steps`);
- the attitude UKF in :mod:`pocketnav.imu.attitude`.
"""

from pocketnav.imu.config import ImuConfig, StepModel
from pocketnav.imu.pdr import ImuResult, ThighAttitude, run_imu, start_pose_of
from pocketnav.imu.placement import Placement, estimate_placement, to_thigh
from pocketnav.imu.step_model import fit_step_model, fit_step_model_report
from pocketnav.imu.steps import Cycles, cycles_to_steps, detect_cycles

__all__ = [
    "Cycles", "ImuConfig", "ImuResult", "Placement", "StepModel", "ThighAttitude",
    "cycles_to_steps", "detect_cycles", "estimate_placement", "fit_step_model",
    "fit_step_model_report", "run_imu", "start_pose_of", "to_thigh",
]
