"""Mixer module: rate loop + control allocation + motor outputs."""
