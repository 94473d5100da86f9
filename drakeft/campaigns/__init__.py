"""Monte Carlo benchmarks of the online estimators on Dask (``drakeft benchmark``).

config (BENCH.yaml grid -> cells), blocks and cell (one Drake simulation and its
metrics), results (results.csv: columns, strict reading), folder (the output
folder: manifest, lock, results.csv made ready), errors, runner (Dask
scheduling, streamed results, resume), report (report.md).
"""
