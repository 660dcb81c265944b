"""The applications on top of the library: the ``powervalve`` command line
(:mod:`~powervalve.apps.cli`, :mod:`~powervalve.apps.commands`), the per-step benchmark
(:mod:`~powervalve.apps.bench`, :mod:`~powervalve.apps.bench_runs`), the Meshcat viewer
(:mod:`~powervalve.apps.viz`, :mod:`~powervalve.apps.meshcat_server`), figures
(:mod:`~powervalve.apps.plot`), URDF inspection (:mod:`~powervalve.apps.inspection`) and
Monte Carlo on Dask (:mod:`~powervalve.apps.montecarlo`). Nothing below imports them; each
extra they need is imported where it is used.
"""
