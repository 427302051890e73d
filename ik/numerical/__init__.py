"""Numerical IK: Newton-Raphson (``newton``) and damped least squares (``dls``, ``_dls_kernel``)."""
