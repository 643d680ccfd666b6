"""IMU processing block: thigh attitude, pocket placement, steps, step length and PDR track."""
