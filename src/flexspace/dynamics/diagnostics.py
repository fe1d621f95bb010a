"""Conserved quantities and energies of the system, compiled.

Linear momentum ``p = sum_k m_k r_dot_k``, angular momentum about the system mass
centre ``h_c = sum_k (r_k - r_c) x m_k r_dot_k + J_k omega_k`` (absolute frame), kinetic
energy ``1/2 sum_i v_i^T M_i v_i`` and the elastic energy of joint springs and modes.
They come from the same ``M_i`` as the dynamics, so they test the equations of motion
(a free-floating robot under internal forces keeps ``p`` and ``h_c`` constant).
"""

from __future__ import annotations

import numpy as np
from numba import njit

from flexspace.dynamics.bodies import first_moment
from flexspace.dynamics.rotations import cross, dot3, mv
from flexspace.dynamics.system import modal_slice_q


@njit(cache=True)
def momentum_com(m, w, q):
    """Returns ``(p, h_c, r_c, total_mass)`` after ``body_terms``: kg m/s, kg m^2/s, m, kg."""
    p = np.zeros(3)
    h0 = np.zeros(3)
    first = np.zeros(3)
    mt = 0.0
    for i in range(m.parent.size):
        n = 6 + m.ns[i]
        hv = mv(w.Mw[i, :n, :n], w.vel[i, :n])
        pi = hv[0:3]
        p += pi
        h0 += cross(w.r[i], pi) + hv[3:6]
        a = modal_slice_q(m, q, i)
        S = np.array(first_moment(m, i, a))
        first += m.mass[i] * w.r[i] + mv(w.A[i], S)
        mt += m.mass[i]
    rc = first / mt
    return p, h0 - cross(rc, p), rc, mt


@njit(cache=True)
def energies(m, w, q, v):
    """Returns ``(kinetic, joint_elastic, modal_elastic, gravity_potential)`` in J."""
    ke = 0.0
    ej = 0.0
    em = 0.0
    eg = 0.0
    for i in range(m.parent.size):
        n = 6 + m.ns[i]
        ke += 0.5 * (w.vel[i, :n] * mv(w.Mw[i, :n, :n], w.vel[i, :n])).sum()
        if m.jk[i] != 0.0:
            ej += 0.5 * m.jk[i] * q[m.qstart[i]] ** 2
        a = modal_slice_q(m, q, i)
        s = a.size
        for b in range(s):
            for c in range(s):
                em += 0.5 * a[b] * m.Ka[i, b, c] * a[c]
        for r in range(m.nEc[i]):  # the curvature's quartic energy (geometric stiffening)
            ce = 0.0
            for b in range(s):
                for c in range(s):
                    ce += a[b] * m.Ec[i, r, b, c] * a[c]
            em += 0.5 * ce * ce
        S = np.array(first_moment(m, i, a))
        eg -= dot3(m.gravity, m.mass[i] * w.r[i] + mv(w.A[i], S))
    return ke, ej, em, eg


@njit(cache=True, _nrt=False)
def dissipation_rate(m, q, v):
    """Power dissipated by joint dampers and modal damping (W, >= 0)."""
    pw = 0.0
    for i in range(m.parent.size):
        if m.jc[i] != 0.0:
            pw += m.jc[i] * v[m.vstart[i]] ** 2
        s = m.ns[i]
        va = m.vstart[i] + m.nj[i]
        for b in range(s):
            for c in range(s):
                pw += v[va + b] * m.Ca[i, b, c] * v[va + c]
    return pw


@njit(cache=True)  # allocates (the sliced assignments)
def body_momenta(m, w, rc, p_out, h_out):
    """Per body: linear momentum (kg m/s) and angular momentum about the point ``rc``
    (kg m^2/s), absolute frame, after ``body_terms``."""
    for i in range(m.parent.size):
        n = 6 + m.ns[i]
        hv = mv(w.Mw[i, :n, :n], w.vel[i, :n])
        p_out[i] = hv[0:3]
        h_out[i] = hv[3:6] + cross(w.r[i] - rc, hv[0:3])
