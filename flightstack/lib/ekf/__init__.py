"""Inertial EKF (error-state, multiplicative attitude) on filterpy, and the estimator around it."""
from flightstack.lib.ekf.estimator import Estimator, EstimatorConfig
from flightstack.lib.ekf.filter import EkfNoise, InertialEkf

__all__ = ["Estimator", "EstimatorConfig", "EkfNoise", "InertialEkf"]
