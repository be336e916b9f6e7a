"""The dimensionless SDOF study (Secs. 6-7): cases, sweeps, formulas, HBM, ``paper``.

Its modules import numpy, scipy and numba only; the plotting ones (sweep_plots,
hbm_plots) import matplotlib, and nothing imports those here.
"""
