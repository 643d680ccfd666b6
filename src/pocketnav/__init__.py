"""pocketnav: indoor pedestrian positioning from a pocket smartphone and a smartwatch.

Pocket pedestrian dead reckoning (thigh-attitude UKF, pitch-based steps and step length) fused with
WiFi RSS from both devices (two-receiver Gaussian mixture ranging, weighted least squares over known
access points) in an extended Kalman filter, after Correa et al., "Advanced Pedestrian Positioning
System to Smartphones and Smartwatches", Sensors 16(11):1903, 2016.

See :mod:`pocketnav.frames` for the frames, time base and units used everywhere.
"""

__version__ = "0.1.0"

from pocketnav.errors import ConfigError, InputError, PocketnavError  # noqa: E402

__all__ = ["__version__", "PocketnavError", "InputError", "ConfigError"]
