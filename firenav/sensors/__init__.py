"""Observation sensors. Each name in an env's `sensors` argument is one entry of the observation Dict."""

from firenav.sensors.base import Sensor, register_sensor
from firenav.sensors.registry import available_sensors, make_sensor

__all__ = ["Sensor", "available_sensors", "make_sensor", "register_sensor"]
