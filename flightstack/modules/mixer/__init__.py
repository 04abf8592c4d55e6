"""Mixer (rate loop + control allocation + motor outputs) and failure detector modules."""
