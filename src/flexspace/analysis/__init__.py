"""Analyses of a robot (linearisation, system modes, Jacobians, identification): the layer above
the simulation and below I/O."""
