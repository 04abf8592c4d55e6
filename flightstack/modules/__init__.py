"""Thin modules: each wires bus topics into one library core (flightstack.lib) at its rate."""
