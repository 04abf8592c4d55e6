"""Control allocation for the M4: effectiveness, OSQP allocator, motor output mapping."""
from flightstack.lib.allocation.allocator import Allocation, AllocatorConfig, ControlAllocator
from flightstack.lib.allocation.effectiveness import effectiveness_about, shift_moments, skew
from flightstack.lib.allocation.mass_properties import MassProperties, mass_properties
from flightstack.lib.allocation.motor_output import MotorOutputs, PwmConfig, motor_outputs

__all__ = ["Allocation", "AllocatorConfig", "ControlAllocator", "effectiveness_about", "shift_moments",
           "skew", "MassProperties", "mass_properties", "MotorOutputs", "PwmConfig", "motor_outputs"]
