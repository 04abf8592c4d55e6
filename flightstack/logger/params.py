"""Logger parameters (PX4's logger module)."""
from flightstack.params import INT32, Param

PARAMS = [
    Param("SDLOG_MODE", INT32, 0, -1, 4, "",
          "When to log (read at start, as PX4): -1 disabled, 0 from arming until disarm, "
          "1 from boot until disarm, 2 from boot until shutdown, 3 as 0 (no AUX1 switch in SITL), "
          "4 from first arming until shutdown"),
]
