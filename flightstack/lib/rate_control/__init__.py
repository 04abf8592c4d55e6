from flightstack.lib.rate_control.rate_control import (RateControlConfig, RateController, RateOutput,
                                                       interpolate_rates)

__all__ = ["RateControlConfig", "RateController", "RateOutput", "interpolate_rates"]
