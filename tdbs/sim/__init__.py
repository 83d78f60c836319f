"""Simulation: the true plant in time and the closed loop."""

from .plant import Plant
from .sensors import Sensors
from .simulate import simulate

__all__ = ["Plant", "Sensors", "simulate"]
