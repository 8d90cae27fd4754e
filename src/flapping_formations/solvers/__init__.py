"""Layer 3, the solvers: the run contract (:mod:`.contract`), the formulations that integrate a
formation in time (collocation, iterative, delay), the batched ensemble engine and the sweep runner.
Imports the model and numerics layers only."""
