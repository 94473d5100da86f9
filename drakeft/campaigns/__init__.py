"""Monte Carlo benchmarks of the online estimators on Dask (``drakeft benchmark``).

config (BENCH.yaml grid -> cells), cell (one Drake simulation and its metrics),
runner (Dask scheduling, streamed results, resume), report (report.md).
"""
