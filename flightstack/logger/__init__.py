"""Flight logs: ULog (PX4 format) from the bus, .tlog from the MAVLink links, tolerant reading."""
from flightstack.logger.reader import UlogRead, UlogReadError, UlogReadWarning, read_ulog
from flightstack.logger.tlog import TlogWriter, read_tlog
from flightstack.logger.ulog_logger import UlogLogger

__all__ = ["UlogLogger", "TlogWriter", "read_tlog", "read_ulog", "UlogRead", "UlogReadError",
           "UlogReadWarning"]
