"""exotwin: a simulation-first digital twin of a hip exoskeleton (Liu et al., assistance torque
estimation via dynamics-aware optimisation)."""

__version__ = "0.1.0"

from exotwin.errors import ExotwinError
from exotwin.types import FEATURE_NAMES, ImuReading, MotorReading, Observation, TorqueCommand

__all__ = ["FEATURE_NAMES", "ExotwinError", "ImuReading", "MotorReading", "Observation", "TorqueCommand", "__version__"]
