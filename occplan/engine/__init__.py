"""The experiment engine (section 5): one run (world -> priors -> tracker -> typed result), run
configs and the code fingerprint that keys the results store, sweeps over configurations x runs,
statistics over runs, executors (local processes, Dask), the SQLite store, fidelity levels, and
the experiments behind the paper's figures.

May import: `occplan.tracking`, `occplan.priors`, `occplan.model` and the base layer.
"""
