"""The unified NMPC (thesis §3.3): ROM-based OCP, real-time-iteration solver, baselines."""
