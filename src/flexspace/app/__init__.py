"""The application: command line, the paper demo, parameter sweeps and the built-in Pinocchio
cross-check."""
