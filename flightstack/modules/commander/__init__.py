from flightstack.modules.commander.module import CommanderModule

__all__ = ["CommanderModule"]
