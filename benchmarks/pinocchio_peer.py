"""The rigid-body peer timed by every benchmark: Pinocchio's ABA on the paper robot with rigid links."""

import numpy as np

from timing import best_of


def us_pinocchio(flexible_joints: bool, n=20000):
    """ABA on the paper robot with rigid links built independently in Pinocchio (tests/pinocchio_ref.py):
    rotors on their own revolutes (flexible joints) or merged with the link (rigid joints)."""
    import dataclasses

    import pinocchio as pin
    from pinocchio_ref import paper_rigid_nodes, pinocchio_model

    nodes = paper_rigid_nodes()
    if not flexible_joints:
        nodes = [dataclasses.replace(nd, stiffness=0.0, damping=0.0) for nd in nodes]
    model, _ = pinocchio_model(nodes)
    data = model.createData()
    rng = np.random.default_rng(0)
    q = pin.neutral(model)
    q[7:] = rng.uniform(-np.pi, np.pi, size=model.nq - 7)
    v = rng.normal(size=model.nv)
    tau = rng.normal(size=model.nv)
    pin.aba(model, data, q, v, tau)

    def f():
        for _ in range(n):
            pin.aba(model, data, q, v, tau)
        return n

    return best_of(f) * 1e6, model.nv
