"""Deployment: run a learned policy without simpilco or JAX.

:mod:`simpilco.deploy.numpy_policy` is a single self-contained file (NumPy
only) that evaluates a policy written by ``simpilco export``
(:mod:`simpilco.export`). Copy it to the robot, or load it by path; importing
it through this package also imports simpilco, and so JAX.
"""
