from flightstack.modules.navigator.module import NavigatorModule

__all__ = ["NavigatorModule"]
