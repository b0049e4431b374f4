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
``urdf_dynamics.chain``). The time derivatives are exact, as in ``inverse_dynamics_jets``, but
by truncated Taylor arithmetic (Griewank and Walther, *Evaluating Derivatives*, 2008, ch. 13):
every quantity of the recursion is a jet ``x_0 + x_1 s + x_2 s^2``, a product's coefficient
``k`` is ``sum_{i+j=k} a_i b_j``, and a joint transform's jet comes from ``X_i`` and its first
two derivatives in ``q_i``. Differentiating the recursion's polynomial in ``s`` twice
symbolically instead (forward over forward) forms ``a'' b + a' b' + a' b' + a b''`` for each
product where the jet forms ``a_2 b_0 + a_1 b_1 + a_0 b_2``: 11 % more operations at n = 7.
A planar ``robot.links`` arm keeps ``inverse_dynamics_jets`` (its Lagrange recursions are
already O(n) per term).
"""

from __future__ import annotations

import math
from typing import Any, NamedTuple

import casadi as ca
import numpy as np

from seadesign.plants.parameters import ArmParameters
from seadesign.plants.symbolic import build_arm, inverse_dynamics_jets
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


#: A jet: the Taylor coefficients ``[x_0, x_1, x_2]`` of ``x(s) = x_0 + x_1 s + x_2 s^2`` (each a
#: CasADi vector), truncated: a product's coefficient ``k`` is ``sum_{i+j=k} a_i b_j``.
Jet = list[Any]

#: The highest jet order ``urdf_rnea`` takes: the joint transforms' jets (``_transform``) are
#: written out to second order, what ``tau''`` needs.
MAX_ORDER = 2


def _product(bilinear: Any, a: Jet, b: Jet) -> Jet:
    """The truncated Cauchy product of the jets ``a`` and ``b`` under ``bilinear``: ``c_k =
    sum_{i+j=k} B(a_i, b_j)``."""
    return [
        sum((bilinear(a[i], b[k - i]) for i in range(1, k + 1)), bilinear(a[0], b[k]))
        for k in range(len(a))
    ]


#: Entries of a joint transform's parts below this share of the largest are zeros, and entries
#: this close to +-1 are +-1: the round-off of a URDF's ``rpy`` in multiples of pi/2
#: (``cos(pi/2) = 6.1e-17``) and of inverting the origin's transform, which CasADi would
#: otherwise multiply out every step. Rounding them moves ``tau`` by ~1e-16 relative.
ROUND_OFF = 1e-15

#: How closely ``X(x) = (A + B cos x + C sin x) X_0`` must reproduce adam's transform at a test
#: angle (relative to its largest entry): exact but for round-off, since a revolute joint's
#: rotation (Rodrigues' formula) is affine in ``cos x`` and ``sin x``.
TRIG_FORM_RTOL = 1e-12


class JointForm(NamedTuple):
    """A revolute joint's transform ``X(x) = R(x) X_0`` (``left``) or ``X_0 R(x)``: ``X_0 =
    X(0)`` constant (the joint's origin), ``R(x) = A + B cos x + C sin x`` the rotation about
    its axis, whichever side leaves ``R`` fewer nonzeros (the side where the axis is a frame's:
    there ``R`` rotates two coordinates of each 3-vector and keeps the third)."""

    X0: ca.DM
    A: ca.DM
    B: ca.DM
    C: ca.DM
    left: bool


def _rounded(P: np.ndarray, scale: float) -> np.ndarray:
    """``P`` with the round-off of ``ROUND_OFF`` (relative to ``scale``) removed at 0 and +-1."""
    P = P.copy()
    P[abs(P) < ROUND_OFF * scale] = 0.0
    for one in (1.0, -1.0):
        P[abs(P - one) < ROUND_OFF * scale] = one
    return P


def _nonzeros(F: JointForm) -> int:
    """The nonzero entries of ``F``'s rotation (``A, B, C``; dense DMs hold explicit zeros)."""
    return sum(int(np.count_nonzero(np.asarray(P.full()))) for P in (F.A, F.B, F.C))


def _trig_form(X: ca.SX, x: ca.SX) -> JointForm:
    """``JointForm`` of the transform ``X(x)``, from ``X`` at ``0, pi, pi/2`` and checked at
    two more angles."""
    f = ca.Function("X", [x], [X])
    at = {t: np.asarray(ca.DM(f(t)).full()) for t in (0.0, math.pi, math.pi / 2, 0.7, 2.3)}
    X0 = at[0.0]
    inv = np.linalg.inv(X0)
    best: JointForm | None = None
    for left in (True, False):
        R = {t: (Xt @ inv if left else inv @ Xt) for t, Xt in at.items()}
        parts = [(R[0.0] + R[math.pi]) / 2, (R[0.0] - R[math.pi]) / 2]
        parts.append(R[math.pi / 2] - parts[0])
        A, B, C = (_rounded(P, 1.0) for P in parts)
        form = JointForm(
            ca.DM(_rounded(X0, float(abs(X0).max()))), ca.DM(A), ca.DM(B), ca.DM(C), left
        )
        if best is None or _nonzeros(form) < _nonzeros(best):
            best = form
    assert best is not None
    scale = float(abs(X0).max())
    for t in (0.7, 2.3):
        Rt = np.asarray((best.A + best.B * math.cos(t) + best.C * math.sin(t)).full())
        dR = np.asarray((best.C * math.cos(t) - best.B * math.sin(t)).full())
        if abs(np.asarray(best.C.full()) @ Rt - dR).max() > TRIG_FORM_RTOL:
            raise RuntimeError("a joint rotation that is not exp(K q)")
        X0n = np.asarray(best.X0.full())
        fit = Rt @ X0n if best.left else X0n @ Rt
        if abs(fit - at[t]).max() > TRIG_FORM_RTOL * scale:
            raise RuntimeError("a joint transform that is not a rotation times its origin's")
    return best


def _rotation(F: JointForm, qj: Jet, m: Jet, transpose: bool) -> Jet:
    """``R(q(s)) m(s)`` (``R^T`` with ``transpose``) as a jet: ``R(q(s)) = R_0 + R' d + R'' d^2 /
    2``, ``d = q_1 s + q_2 s^2``, has the coefficients ``R_0``, ``q_1 R'`` and ``q_2 R' + q_1^2
    R'' / 2``. A rotation about a fixed axis is ``exp(K q)``, so ``R' = K R`` and ``R'' = K^2 R``
    with ``K = C`` (``_trig_form`` checks it), and ``(R^T)' = K^T R^T``: the derivatives cost
    ``K``'s few entries (+-1 for a frame's axis) on ``R_0 m``, not products with ``cos, sin``."""
    order = len(m) - 1
    c, s = ca.cos(qj[0]), ca.sin(qj[0])
    R0 = F.A + F.B * c + F.C * s
    R0, K = (R0.T, F.C.T) if transpose else (R0, F.C)
    out = [R0 @ mk for mk in m]
    d1 = [K @ o for o in out[:order]]  # R' m_0, R' m_1
    if order >= 1:
        out[1] = out[1] + qj[1] * d1[0]
    if order >= 2:
        out[2] = out[2] + qj[1] * d1[1] + qj[2] * d1[0] + (0.5 * qj[1] ** 2) * (K @ d1[0])
    return out


def _transform(F: JointForm, qj: Jet, m: Jet, transpose: bool) -> Jet:
    """``X(q(s)) m(s)`` (``X^T`` with ``transpose``) as a jet: the rotation's jet
    (``_rotation``) and the constant origin ``X_0`` coefficient by coefficient, ``X m = R X_0
    m`` and ``X^T f = X_0^T R^T f`` (``left``), else ``X m = X_0 R m``, ``X^T f = R^T X_0^T f``."""
    if F.left and not transpose:
        return _rotation(F, qj, [F.X0 @ c for c in m], False)
    if F.left:
        return [F.X0.T @ c for c in _rotation(F, qj, m, True)]
    if not transpose:
        return [F.X0 @ c for c in _rotation(F, qj, m, False)]
    return _rotation(F, qj, [F.X0.T @ c for c in m], True)


def _joint(algos: Any, i: int, x: ca.SX) -> ca.SX:
    """Node ``i``'s joint transform ``X_i`` as an expression of its angle ``x`` (constant for a
    fixed joint)."""
    return ca.SX(algos._joints_per_node[i].spatial_transform(q=algos.math.asarray(x)).array)


def urdf_rnea(p: ArmParameters, q: Jet, v: Jet, a: Jet, w: ca.SX) -> Jet:
    """The jet of ``tau = M(q) a + C(q, v) v + g(q)`` of the URDF arm ``p`` with payload masses
    ``w`` along the jets ``q, v, a`` (each a list of coefficient vectors over the joints, of one
    order up to ``MAX_ORDER``), by the recursion of the module docstring in truncated Taylor
    arithmetic; order 0 (one coefficient each) is the plain recursion."""
    K = len(q)
    assert K - 1 <= MAX_ORDER and len(v) == len(a) == K
    algos, inertia = _tree(p, w)
    nodes = algos._node_count
    g = ca.DM([0.0, 0.0, -p.gravity, 0.0, 0.0, 0.0])
    zero6, zero, x = ca.SX.zeros(6), ca.SX(0.0), ca.SX.sym("x")
    X: list[Any] = [None] * nodes
    trig: list[Any] = [None] * nodes
    vel: list[Jet] = [[]] * nodes
    f: list[Jet] = [[]] * nodes
    acc: list[Jet] = [[]] * nodes
    qj: list[Jet] = [[zero] * K] * nodes
    tau: list[Jet] = [[zero] * K for _ in range(q[0].shape[0])]

    def move(i: int, m: Jet, transpose: bool = False) -> Jet:
        """``X_i m`` (``X_i^T m``) as a jet."""
        if algos._joint_indices_per_node[i] is None:
            return [(X[i].T if transpose else X[i]) @ c for c in m]
        return _transform(trig[i], qj[i], m, transpose)

    for i in algos._node_indices:
        if i == algos._root_index:
            X[i] = ca.SX(algos._root_spatial_transform.array)
            vel[i], acc[i] = [zero6] * K, [X[i] @ (-g)] + [zero6] * (K - 1)
        else:
            j, parent = algos._joint_indices_per_node[i], algos._parent_indices[i]
            X[i] = _joint(algos, i, zero if j is None else x)
            if j is not None:
                qj[i] = [c[j] for c in q]
                trig[i] = _trig_form(X[i], x)
            vel[i], acc[i] = move(i, vel[parent]), move(i, acc[parent])
            if j is not None:
                S = ca.SX(algos._motion_subspaces[i].array)
                Sv = [S * c[j] for c in v]
                vel[i] = [c + d for c, d in zip(vel[i], Sv, strict=True)]
                turn = _product(_cross_motion, vel[i], Sv)
                acc[i] = [c + S * d[j] + e for c, d, e in zip(acc[i], a, turn, strict=True)]
        Iv = [inertia[i] @ c for c in vel[i]]
        spin = _product(_cross_force, vel[i], Iv)
        f[i] = [inertia[i] @ c + e for c, e in zip(acc[i], spin, strict=True)]
    for i in algos._rev_node_indices:
        if i == algos._root_index:
            continue
        j = algos._joint_indices_per_node[i]
        if j is not None:
            S = ca.SX(algos._motion_subspaces[i].array)
            tau[j] = [ca.dot(S, c) for c in f[i]]
        parent = algos._parent_indices[i]
        if parent >= 0:
            f[parent] = [c + d for c, d in zip(f[parent], move(i, f[i], True), strict=True)]
    return [ca.vertcat(*[t[k] for t in tau]) for k in range(K)]


def reference_dynamics(p: ArmParameters) -> ca.Function:
    """``(r, w) -> (tau, tau', tau'', g(q_r), dg/dw(q_r))``, the outputs of
    ``plants.symbolic.inverse_dynamics_jets`` (``r`` per joint ``[q, q', q'', q''', q'''']``),
    by ``urdf_rnea`` for a URDF arm, along the jets ``q = [q, q', q''/2]``, ``v = [q', q'',
    q'''/2]``, ``a = [q'', q''', q''''/2]`` (``tau' = tau_1``, ``tau'' = 2 tau_2``); a planar
    arm's is ``inverse_dynamics_jets``."""
    if p.urdf is None:
        return inverse_dynamics_jets(p)
    n, P = p.n_joints, p.n_payloads
    r, w = ca.SX.sym("r", 5 * n), ca.SX.sym("w", P)
    jet = ca.reshape(r, 5, n).T  # n x 5
    q, v, a = ([jet[:, d], jet[:, d + 1], 0.5 * jet[:, d + 2]] for d in range(3))
    tau = urdf_rnea(p, q, v, a, w)
    zeros = ca.SX.zeros(n)
    g = urdf_rnea(p, [jet[:, 0]], [zeros], [zeros], w)[0]
    outs = [tau[0], tau[1], 2.0 * tau[2], g, ca.jacobian(g, w)]
    return ca.Function(
        "arm_reference_dynamics",
        [r, w],
        outs,
        ["r", "w"],
        ["tau", "tau_d1", "tau_d2", "g", "dg_dw"],
        {"cse": True},
    )


def _congruence(X: Any, inertia: ca.SX) -> ca.SX:
    """``X^T I X`` for a symmetric ``I``: only its upper triangle formed, mirrored."""
    T = inertia @ X
    out = ca.SX(6, 6)
    for a in range(6):
        for b in range(a, 6):
            out[a, b] = out[b, a] = ca.dot(X[:, a], T[:, b])
    return out


def urdf_mass_matrix(p: ArmParameters, q: ca.SX, w: ca.SX) -> ca.SX:
    """``M(q)`` of the URDF arm ``p`` with payload masses ``w`` by the composite-rigid-body
    algorithm (Featherstone 2008, Table 6.2) on ``urdf_rnea``'s transforms (``_trig_form``):

        I^c_p += X_i^T I^c_i X_i   (tip to base),   F = I^c_i S_i,   M_ii = S_i^T F,
        M_ij = M_ji = S_j^T (X^T ... F)   (F carried to each ancestor j).

    Only the upper triangle of each congruence is formed (it is symmetric)."""
    algos, inertia = _tree(p, w)
    x, zero = ca.SX.sym("x"), ca.SX(0.0)
    form: dict[int, JointForm | ca.SX] = {}
    for i in algos._node_indices:
        if i == algos._root_index:
            continue
        j = algos._joint_indices_per_node[i]
        form[i] = _joint(algos, i, zero) if j is None else _trig_form(_joint(algos, i, x), x)

    def up(i: int, f: ca.SX) -> ca.SX:
        """``X_i^T f``."""
        F = form[i]
        if isinstance(F, JointForm):
            moved: ca.SX = _transform(F, [q[algos._joint_indices_per_node[i]]], [f], True)[0]
            return moved
        return F.T @ f

    Ic = list(inertia)
    for i in algos._rev_node_indices:
        parent = algos._parent_indices[i]
        if i == algos._root_index or parent < 0:
            continue
        F = form[i]
        if isinstance(F, JointForm):
            qi = q[algos._joint_indices_per_node[i]]
            R = F.A + F.B * ca.cos(qi) + F.C * ca.sin(qi)
            steps = [R, F.X0] if F.left else [F.X0, R]
        else:
            steps = [F]
        carried = Ic[i]
        for X in steps:
            carried = _congruence(X, carried)
        Ic[parent] = Ic[parent] + carried
    n = q.shape[0]
    M = ca.SX(n, n)
    for i in algos._node_indices:
        j = algos._joint_indices_per_node[i]
        if i == algos._root_index or j is None:
            continue
        F = Ic[i] @ ca.SX(algos._motion_subspaces[i].array)
        M[j, j] = ca.dot(ca.SX(algos._motion_subspaces[i].array), F)
        k = i
        while algos._parent_indices[k] != algos._root_index and algos._parent_indices[k] >= 0:
            F = up(k, F)
            k = algos._parent_indices[k]
            jk = algos._joint_indices_per_node[k]
            if jk is not None:
                M[jk, j] = M[j, jk] = ca.dot(ca.SX(algos._motion_subspaces[k].array), F)
    return M


def mass_matrix(p: ArmParameters, q: ca.SX, w: ca.SX) -> ca.SX:
    """The nominal arm's ``M(q)`` as the arm-level law forms it: ``urdf_mass_matrix`` for a URDF
    arm (on the transforms of its reference dynamics; adam's own costs 1.7-2.2 times the
    operations), the plants' ``link_side.chain`` for a planar one."""
    if p.urdf is None:
        return build_arm(p).mass_matrix(q, w)
    return urdf_mass_matrix(p, q, w)
