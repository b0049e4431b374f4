"""The nominal arm's inverse dynamics along a reference jet, by the recursive Newton-Euler
algorithm: what the arm-level law (``law.collocated_law``) evaluates every step, on the
controller, so its operation count is the exported C's cost.

``plants.symbolic.inverse_dynamics_jets`` forms ``tau = M(q) q'' + h(q, q')`` from the URDF
arm's mass matrix (adam's composite-rigid-body algorithm, n^2 entries) and bias force, then
differentiates it twice in time: for a 7-joint spatial arm that is ~25,500 operations. The
recursive Newton-Euler algorithm (Luh, Walker and Paul, ASME J. Dyn. Sys. 102, 1980; in
Featherstone's spatial notation, *Rigid Body Dynamics Algorithms*, 2008, Table 5.1) gives the
same ``tau`` in O(n), here over adam's own tree, joint transforms ``X_i(q_i)``, motion
subspaces ``S_i`` and spatial inertias ``I_i`` (adam's ``[linear; angular]`` order, its mixed
representation with the fixed base at the identity: the world frame), with the joint
accelerations adam's reduced RNEA leaves out:

    v_i = X_i v_p + S_i q_i',   a_i = X_i a_p + S_i q_i'' + v_i x S_i q_i',   a_0 = -g,
    f_i = I_i a_i + v_i x* I_i v_i,   tau_i = S_i^T f_i,   f_p += X_i^T f_i   (tip to base),

``x``/``x*`` the spatial cross products of motion and force vectors. A tip payload ``w`` is a
point mass added to its link's spatial inertia (adam's ``spatial_inertia`` with no rotational
inertia: the same point-mass loads ``w J^T J`` and ``J^T w (J' q' + g e_z)`` as
``urdf_dynamics.chain``). The time derivatives are exact, as in ``inverse_dynamics_jets``: the
jet as a Taylor polynomial in ``s``, differentiated at ``s = 0``. A planar ``robot.links`` arm
keeps ``inverse_dynamics_jets`` (its Lagrange recursions are already O(n) per term).
"""

from __future__ import annotations

import math
from typing import Any

import casadi as ca

from seadesign.plants.parameters import ArmParameters
from seadesign.plants.symbolic import inverse_dynamics_jets
from seadesign.plants.urdf_dynamics import kindyn, slot_point


def _cross_motion(v: ca.SX, m: ca.SX) -> ca.SX:
    """``v x m`` for spatial motion vectors in adam's ``[linear; angular]`` order:
    ``[w x ml + vl x mw; w x mw]``."""
    vl, w, ml, mw = v[0:3], v[3:6], m[0:3], m[3:6]
    return ca.vertcat(ca.cross(w, ml) + ca.cross(vl, mw), ca.cross(w, mw))


def _cross_force(v: ca.SX, f: ca.SX) -> ca.SX:
    """``v x* f`` for a force ``f = [fl; n]``: ``[w x fl; vl x fl + w x n]``."""
    vl, w, fl, fn = v[0:3], v[3:6], f[0:3], f[3:6]
    return ca.vertcat(ca.cross(w, fl), ca.cross(vl, fl) + ca.cross(w, fn))


def _point_inertia(c: list[float]) -> ca.DM:
    """A unit point mass at ``c`` as adam's spatial inertia (``spatial_math.spatial_inertia``
    with no rotational inertia): ``[[1, S(c)^T], [S(c), S(c) S(c)^T]]``, ``S(c)`` the cross
    product matrix."""
    S = ca.DM(ca.skew(ca.DM(c)))
    return ca.vertcat(ca.horzcat(ca.DM.eye(3), S.T), ca.horzcat(S, S @ S.T))


def _tree(p: ArmParameters, w: ca.SX) -> tuple[Any, list[ca.SX]]:
    """adam's algorithms object of ``p``'s URDF and every node's spatial inertia with the
    payload slots' point masses ``w`` added."""
    assert p.urdf is not None
    kd = kindyn(p.urdf, p.gravity)
    algos = kd.rbdalgos
    inertias = [ca.SX(algos._spatial_inertias[i].array) for i in range(algos._node_count)]
    for s, slot in enumerate(p.payload_slots):
        link = p.urdf.child_links[slot.link]
        idx = algos.model.tree.get_idx_from_name(link)
        c = slot_point(p, slot.link, slot.distance, slot.offset)
        inertias[idx] = inertias[idx] + w[s] * _point_inertia(c)
    return algos, inertias


def urdf_rnea(p: ArmParameters, q: ca.SX, v: ca.SX, a: ca.SX, w: ca.SX) -> ca.SX:
    """``tau = M(q) a + C(q, v) v + g(q)`` of the URDF arm ``p`` with payload masses ``w``, by
    the recursion of the module docstring."""
    algos, inertia = _tree(p, w)
    n = algos._node_count
    g = ca.DM([0.0, 0.0, -p.gravity, 0.0, 0.0, 0.0])
    X: list[Any] = [None] * n
    vel: list[Any] = [None] * n
    f: list[Any] = [None] * n
    acc: list[Any] = [None] * n
    tau = [ca.SX(0.0)] * q.shape[0]
    zero = ca.SX(0.0)
    wrap = algos.math.asarray  # adam's array type, which its joints take
    for i in algos._node_indices:
        parent = algos._parent_indices[i]
        if i == algos._root_index:
            X[i] = ca.SX(algos._root_spatial_transform.array)
            vel[i], acc[i] = ca.SX.zeros(6), X[i] @ (-g)
        else:
            j = algos._joint_indices_per_node[i]
            qi, vi, ai = (zero, zero, zero) if j is None else (q[j], v[j], a[j])
            X[i] = ca.SX(algos._joints_per_node[i].spatial_transform(q=wrap(qi)).array)
            S = ca.SX(algos._motion_subspaces[i].array)
            vel[i] = X[i] @ vel[parent] + S * vi
            acc[i] = X[i] @ acc[parent] + S * ai + _cross_motion(vel[i], S * vi)
        f[i] = inertia[i] @ acc[i] + _cross_force(vel[i], inertia[i] @ vel[i])
    for i in algos._rev_node_indices:
        if i == algos._root_index:
            continue
        j = algos._joint_indices_per_node[i]
        if j is not None:
            tau[j] = ca.dot(ca.SX(algos._motion_subspaces[i].array), f[i])
        parent = algos._parent_indices[i]
        if parent >= 0:
            f[parent] = f[parent] + X[i].T @ f[i]
    return ca.vertcat(*tau)


def reference_dynamics(p: ArmParameters) -> ca.Function:
    """``(r, w) -> (tau, tau', tau'', g(q_r), dg/dw(q_r))``, the outputs of
    ``plants.symbolic.inverse_dynamics_jets`` (``r`` per joint ``[q, q', q'', q''', q'''']``),
    by ``urdf_rnea`` for a URDF arm; a planar arm's is ``inverse_dynamics_jets``."""
    if p.urdf is None:
        return inverse_dynamics_jets(p)
    n, P = p.n_joints, p.n_payloads
    r, w, s = ca.SX.sym("r", 5 * n), ca.SX.sym("w", P), ca.SX.sym("s")
    jet = ca.reshape(r, 5, n).T  # n x 5
    q = sum((jet[:, i] * s**i / math.factorial(i) for i in range(5)), ca.SX.zeros(n))
    v = ca.jacobian(q, s)
    tau = urdf_rnea(p, q, v, ca.jacobian(v, s), w)
    d1 = ca.jacobian(tau, s)
    d2 = ca.jacobian(d1, s)
    zeros = ca.SX.zeros(n)
    g = urdf_rnea(p, jet[:, 0], zeros, zeros, w)
    outs = [ca.substitute(e, s, 0.0) for e in (tau, d1, d2)] + [g, ca.jacobian(g, w)]
    return ca.Function(
        "arm_reference_dynamics",
        [r, w],
        outs,
        ["r", "w"],
        ["tau", "tau_d1", "tau_d2", "g", "dg_dw"],
        {"cse": True},
    )
