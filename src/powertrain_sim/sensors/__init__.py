"""Sensor models: what a speed sensor on the vehicle would report of a true motion.

``tooth``: a tooth-timing (magnetic pickup / Hall) speed sensor on a toothed wheel,
teeth per revolution, capture-timer resolution and edge jitter; the speed computed per
tooth period and resampled onto a uniform grid (docs/model.md, "Speed sensors"). ``invert``: the speed a
tooth-timed measurement came from (the sensor model inverted). No rclpy.
"""

from .invert import deconvolve
from .tooth import ANGLE_POINTS, ToothSensor, measure, tooth_speeds, tooth_times, travelled

__all__ = ["ANGLE_POINTS", "ToothSensor", "deconvolve", "measure", "tooth_speeds", "tooth_times", "travelled"]
