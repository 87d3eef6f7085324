"""The PPCLMP model (planar piecewise continuous lumped muscle parameter model): anthropometry
(Table 1), lumped muscle parameters, the three phase dynamics, the gait cycle and its errors.
Pure physics on arrays and dataclasses; imports nothing from the other packages."""
from .anthropometry import Body, Subject
from .cycle import GaitCycle, GaitEvent, simulate_cycle
from .errors import ModelInputError
from .params import WALKING_IC_DEG, MuscleParams
from .periodic import PeriodicGait, find_periodic_gait
from .state import IC_NAMES, STATE_NAMES, InitialConditions

__all__ = ["Body", "Subject", "GaitCycle", "GaitEvent", "simulate_cycle", "ModelInputError", "MuscleParams",
           "IC_NAMES", "STATE_NAMES", "InitialConditions", "WALKING_IC_DEG", "find_periodic_gait", "PeriodicGait"]
