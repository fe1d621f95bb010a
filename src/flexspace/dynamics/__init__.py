"""The compiled physics (paper §2): rotations, kinematics (eqs. 36-59), body dynamics (eqs. 26-32),
articulated-body and composite system equations (eqs. 92-97), joint loads (eqs. 66-89), friction
(eqs. 60-65, 90-91) and diagnostics. Numba kernels on ``ModelArrays``/``Workspace``; no I/O."""
