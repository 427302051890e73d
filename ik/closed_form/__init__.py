"""Closed-form IK of the arm families, picked by :mod:`.dispatch`.

Modules: ``puma`` (PUMA-type 6R), ``stanford`` (RRP + spherical wrist), ``arm4dof`` (yaw + three
pitch joints), ``planar2r``; their compiled cores (``_*_kernel``, ``_puma_batch``) and the
joint-axis checks they share (``axes``).
"""
