"""Failure detection and isolation: rotor effectiveness estimation, flags, attitude check."""
from flightstack.lib.failure_detector.attitude_check import AttitudeCheckConfig, AttitudeFailureCheck
from flightstack.lib.failure_detector.effectiveness_estimator import EffectivenessEstimator, EstimatorConfig
from flightstack.lib.failure_detector.isolation import IsolationConfig, IsolationEvent, RotorFailureIsolator

__all__ = ["AttitudeCheckConfig", "AttitudeFailureCheck", "EffectivenessEstimator", "EstimatorConfig",
           "IsolationConfig", "IsolationEvent", "RotorFailureIsolator"]
