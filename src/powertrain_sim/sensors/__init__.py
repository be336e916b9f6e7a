"""Sensor models: what a speed sensor on the vehicle would report of a true motion.

``tooth``: a tooth-timing (magnetic pickup / Hall) speed sensor on a toothed wheel,
teeth per revolution, capture-timer resolution and edge jitter; the speed computed per
tooth period and resampled onto a uniform grid (docs/model.md, "Speed sensors"). No rclpy.
"""

from .tooth import ToothSensor, measure, tooth_speeds, tooth_times

__all__ = ["ToothSensor", "measure", "tooth_speeds", "tooth_times"]
