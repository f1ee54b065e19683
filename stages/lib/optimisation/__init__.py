"""Sparse nonlinear least squares shared by the optimisation stages.

The crocoddyl split: a *residual* model computes r(x) and its sparse Jacobian; the activation
is quadratic (terms that are not squares in 000 enter through their square root); a
:class:`CostSum` holds named, weighted terms switched and re-weighted from YAML; the
:func:`~stages.lib.optimisation.solver.levenberg_marquardt` solver exploits the sparsity.
"""
