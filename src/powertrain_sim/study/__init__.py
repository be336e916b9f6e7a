"""Analyses built on the models, in two parts:

- ``study.vehicle``: the 4DOF vehicle model's parameters (identify, from Table 1's modal
  targets) and parameter studies (sweep4dof: Fig. 6 sweep, Fig. 7 4DOF vs 2DOF);
- ``study.sdof``: the dimensionless SDOF study of Secs. 6-7 (Table 3 cases, RK4 sweeps,
  formulas, harmonic balance, the ``paper`` reproduction) and ``bridge``, which maps a
  vehicle and an engine ramp onto the SDOF to check its predictions.

``powertrain_sim.pool`` runs either part's cases over the local cores.
"""
