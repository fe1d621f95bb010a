"""Time integration, inputs, trajectories and controllers (paper §3, eqs. 98-106): the layer that
advances a ``Robot`` in time. Imports the dynamics, the model and ``flexspace.robot``; no I/O."""
