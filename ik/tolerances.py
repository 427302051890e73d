"""The IK solvers' default tolerances, in one place (the command line's help shows them).

One name per meaning. The compiled kernels read these as compile-time constants (numba freezes a
module global into the code), so a change here takes effect once the kernels are compiled anew.
Importing this module costs nothing: the help of ``ikservo ik`` reads it without loading a solver.
"""

GEOMETRY = 1e-9  # [m] intersections and tangencies, and the closed forms' reach
CLOSED_FORM_ROTATION = 1e-9  # [rad] orientations an arm can take only in part (closed forms)
STRICT = 1e-10  # [m] and [rad]: damped least squares, and Newton-Raphson from the command line
# The closed forms' checks and bookkeeping:
PARALLEL = 1e-9  # [1] unit axes whose |cos| is this close to 1 are parallel, to 0 normal
LIMIT = 1e-9  # [rad or m] a joint value this far past a limit is rounding: moved onto the limit
DUPLICATE = 1e-9  # [rad or m] solutions whose joints all agree this closely are one solution
ORTHONORMAL = 1e-9  # [1] largest |RᵀR − I| entry a pose's rotation block may have (check_pose)
