"""Flight logs: ULog (PX4 format) from the bus, tolerant reading. (The MAVLink links' .tlog
lives with them, in mavlink/tlog.py.)"""
from flightstack.logger.reader import UlogRead, UlogReadError, UlogReadWarning, read_ulog
from flightstack.logger.ulog_logger import UlogLogger

__all__ = ["UlogLogger", "read_ulog", "UlogRead", "UlogReadError", "UlogReadWarning"]
