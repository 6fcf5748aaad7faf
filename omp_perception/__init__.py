"""
Perception, above the core.

The camera's calibration and line detector (eq 24), the compass, and sensor noise as a function of
the reading's stamp.
"""
