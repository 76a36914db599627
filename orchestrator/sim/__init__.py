"""Simulation: the FMU (fmu.py), one design point's evaluation over its rides (evaluator.py),
what a worker process does (tasks.py), the guarded process pool (workers.py) and the Dask
cluster (cluster.py). outcomes.py, the shapes a simulated design takes, loads without fmpy;
the rest needs it."""
