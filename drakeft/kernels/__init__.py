"""drakeft.kernels: numba kernels and the numpy helpers around them.

Layer: numerics, below everything else. Imports numpy, numba and math only, never
pydrake, so drakeft.online (a robot's control callback) runs without Drake.
drakeft.dynamics re-exports these kernels under their old names.
"""
