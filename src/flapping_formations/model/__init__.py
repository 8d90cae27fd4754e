"""Layer 2, the model: the equations (thrust, drag, wake kernel, their linearisation), the formation
geometry, flapping velocities and the laws the engines run (the solved leader, separation-preserving
flapping).  Imports only :mod:`flapping_formations.numerics`."""

from .equations import PAPER, ExponentialWake, Model, WakeKernel, as_model
from .flapping import Flapping
from .formation import LINE, RING, Formation, Outcome

__all__ = ["PAPER", "ExponentialWake", "Model", "WakeKernel", "as_model", "Flapping", "LINE", "RING",
           "Formation", "Outcome"]
