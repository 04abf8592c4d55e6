"""Envelope module: the remaining flight envelope from the failure detector's estimate."""
