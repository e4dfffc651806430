"""The sweep over the paper's hover grid (``bench sweep``), in lockstep simulation with the companion.

* :mod:`~bench.trials.sweep.grid`: the grid spec (TOML) and its runs;
* :mod:`~bench.trials.sweep.flights`: one run (and the grasp figure's flight), the function a worker runs;
* :mod:`~bench.trials.sweep.runner`: the runs not yet done, on local processes or Ray; then the table and figures;
* :mod:`~bench.trials.sweep.table`: the results table (CSV, Parquet with pyarrow);
* :mod:`~bench.trials.sweep.figures`: the paper's three hover figures and the grasp figure (``plots`` extra);
* :mod:`~bench.trials.sweep.analysis`: what the model expects (X against the optimum, 1 + 3/4 (r_c/R)^2).
"""
