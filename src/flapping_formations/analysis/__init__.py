"""Layer 4, the paper's results: the solo flyer and its asymptotics, separation-preserving flapping,
Floquet stability, in-phase/out-of-phase strategies, perturbed followers and emergent equilibria."""
