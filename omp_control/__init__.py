"""
The platform and the law: the pure numeric core at the bottom of the package.

The model of eqs 1-9 and its RK4 integration (the master predicts with it, the simulator
integrates it), the backstepping controller (eqs 10-23), the reference paths, the servo and
master logic, the exact-time synchroniser, the parameter table and the configuration. It
imports numpy, PyYAML and the standard library only.
"""
