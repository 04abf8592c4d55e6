"""Reference trajectories: geometric paths with cornering arcs, jerk-limited time
parametrisation, agile collocation of intermediate references, and a kinematic follower."""
from flightstack.lib.trajectory.collocation import collocate
from flightstack.lib.trajectory.path import Path
from flightstack.lib.trajectory.profile import TimedPath, TrajectoryLimits, leg_limits

__all__ = ["Path", "TimedPath", "TrajectoryLimits", "collocate", "leg_limits"]
