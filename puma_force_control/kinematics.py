"""Closed-form kinematics of the thesis PUMA 560 (Dede 2003, section 4.1.1).

Frame 0 is the thesis base frame (`world`). With theta23 = theta2 + theta3 (eq. 4.8):
    C06 = e^{u3 th1} e^{u2 th23} e^{u3 th4} e^{u2 th5} e^{u3 th6}                       (4.7)
    r   = e^{u3 th1} [u1 (d4 s23 + a2 c2) + u2 d2] + u3 (d4 c23 - a2 s2)               (4.10)
    p   = r + d_p C06 u3                                                              (4.9)
Here d2 = s2 = 81.5 mm, a2 = 300 mm, d4 = s4 = 304.5 mm, d_p = 120 mm (table 4.1).

The inverse is solved analytically for the wrist point r = p - d_p C06 u3 (joints 1-3) and
the ZYZ wrist (joints 4-6): 2 shoulder x 2 elbow x 2 wrist = 8 branches. The branch nearest to
``q_near`` is returned with every angle wrapped to its nearest equivalent of ``q_near``;
``inverse_kinematics_all`` returns all of them.
Scalar ``math`` is used on purpose: these run in the 1 kHz loop, where numpy's per-call overhead
on 3-vectors dominates. ``PumaKinematics`` holds the four lengths of one parameter file (no
module-level robot state); ``robots.puma.PumaModel`` puts it behind the robot-model contract.
"""
import math

import numpy as np

TWO_PI = 2.0 * math.pi
# |sin th5| below this is the wrist singularity: th4 and th6 are then only defined as a sum/difference.
WRIST_SINGULARITY = 1e-9
_REACH_TOLERANCE = 1e-12


def _check_vector(name, value, size):
    """A finite float vector of the given size, as a list (cheap: runs in the 1 kHz loop)."""
    if type(value) is np.ndarray and value.shape == (size,) and value.dtype == np.float64:
        values = value.tolist()
        # the fast path: a sum is finite only if every term is (bar an overflow, checked below)
        if math.isfinite(sum(values)):
            return values
    if getattr(value, "ndim", 1) != 1 or len(value) != size:
        shape = getattr(value, "shape", (len(value),) if hasattr(value, "__len__") else ())
        raise ValueError(f"{name} must have shape ({size},), got {tuple(shape)}")
    values = [float(v) for v in value]
    if not all(math.isfinite(v) for v in values):
        raise ValueError(f"{name} must be finite, got {values}")
    return values


def _check_rotation(R):
    """R as nested lists; rejects non-finite, non-orthonormal or reflecting matrices."""
    if getattr(R, "shape", None) != (3, 3):
        R = np.asarray(R, dtype=float)
        if R.shape != (3, 3):
            raise ValueError(f"R must have shape (3, 3), got {R.shape}")
    rows = R.tolist()
    (a, b, c), (d, e, f), (g, h, i) = rows
    # a sum is finite only if every term is (an overflow means huge entries: not a rotation)
    if not math.isfinite(a + b + c + d + e + f + g + h + i):
        if not all(math.isfinite(v) for v in (a, b, c, d, e, f, g, h, i)):
            raise ValueError("R must be finite")
    # columns orthonormal and det = +1 (to 1e-6: references may come through float messages)
    dots = (a * a + d * d + g * g - 1.0, b * b + e * e + h * h - 1.0, c * c + f * f + i * i - 1.0,
            a * b + d * e + g * h, a * c + d * f + g * i, b * c + e * f + h * i)
    det = a * (e * i - f * h) - b * (d * i - f * g) + c * (d * h - e * g)
    if max(dots) > 1e-6 or min(dots) < -1e-6 or not det >= 0.0:
        raise ValueError("R must be a rotation matrix (orthonormal, det +1)")
    return rows


def _rotation(q1, q23, q4, q5, q6):
    """C06 of eq. 4.7 as nested lists (3x3)."""
    c1, s1 = math.cos(q1), math.sin(q1)
    c23, s23 = math.cos(q23), math.sin(q23)
    c4, s4 = math.cos(q4), math.sin(q4)
    c5, s5 = math.cos(q5), math.sin(q5)
    c6, s6 = math.cos(q6), math.sin(q6)
    # W = Rz(q4) Ry(q5) Rz(q6)
    w00 = c4 * c5 * c6 - s4 * s6
    w01 = -c4 * c5 * s6 - s4 * c6
    w02 = c4 * s5
    w10 = s4 * c5 * c6 + c4 * s6
    w11 = -s4 * c5 * s6 + c4 * c6
    w12 = s4 * s5
    w20, w21, w22 = -s5 * c6, s5 * s6, c5
    # A = Rz(q1) Ry(q23)
    a00, a01, a02 = c1 * c23, -s1, c1 * s23
    a10, a11, a12 = s1 * c23, c1, s1 * s23
    a20, a21, a22 = -s23, 0.0, c23
    return [
        [a00 * w00 + a01 * w10 + a02 * w20, a00 * w01 + a01 * w11 + a02 * w21, a00 * w02 + a01 * w12 + a02 * w22],
        [a10 * w00 + a11 * w10 + a12 * w20, a10 * w01 + a11 * w11 + a12 * w21, a10 * w02 + a11 * w12 + a12 * w22],
        [a20 * w00 + a21 * w10 + a22 * w20, a20 * w01 + a21 * w11 + a22 * w21, a20 * w02 + a21 * w12 + a22 * w22],
    ]



def _wrap_near(angle, reference):
    return angle + TWO_PI * round((reference - angle) / TWO_PI)



def _wrist_solutions(R, q1, q23, q4_near):
    """(q4, q5, q6) with Rz(q4) Ry(q5) Rz(q6) = W = (Rz(q1) Ry(q23))^T R: 2 branches, 1 if singular."""
    c1, s1 = math.cos(q1), math.sin(q1)
    c23, s23 = math.cos(q23), math.sin(q23)
    (r00, r01, r02), (r10, r11, r12), (r20, r21, r22) = R
    # rows of A^T: (c1 c23, s1 c23, -s23), (-s1, c1, 0), (c1 s23, s1 s23, c23)
    w02 = c1 * c23 * r02 + s1 * c23 * r12 - s23 * r22
    w12 = -s1 * r02 + c1 * r12
    w22 = c1 * s23 * r02 + s1 * s23 * r12 + c23 * r22
    s5 = math.hypot(w02, w12)
    if s5 < WRIST_SINGULARITY:
        # q5 = 0 or pi: only q4 + q6 (or q6 - q4) is defined; keep q4 where it is.
        w00 = c1 * c23 * r00 + s1 * c23 * r10 - s23 * r20
        w10 = -s1 * r00 + c1 * r10
        if w22 > 0.0:
            return [(q4_near, 0.0, math.atan2(w10, w00) - q4_near)]
        return [(q4_near, math.pi, q4_near + math.atan2(w10, -w00))]
    w20 = c1 * s23 * r00 + s1 * s23 * r10 + c23 * r20
    w21 = c1 * s23 * r01 + s1 * s23 * r11 + c23 * r21
    q5 = math.atan2(s5, w22)
    q4 = math.atan2(w12, w02)
    q6 = math.atan2(w21, -w20)
    return [(q4, q5, q6), (q4 + math.pi, -q5, q6 + math.pi)]



def _nearest(branches, n1, n2, n3):
    """The branch (a, b, c) nearest (n1, n2, n3) after wrapping each angle to its reference
    (_wrap_near inlined: this runs twice per IK, up to twice per control cycle)."""
    best, best_cost = None, math.inf
    for a, b, c in branches:
        a += TWO_PI * round((n1 - a) / TWO_PI)
        b += TWO_PI * round((n2 - b) / TWO_PI)
        c += TWO_PI * round((n3 - c) / TWO_PI)
        cost = (a - n1) ** 2 + (b - n2) ** 2 + (c - n3) ** 2
        if cost < best_cost:
            best, best_cost = (a, b, c), cost
    return best



class PumaKinematics:
    """The closed-form kinematics of one PUMA geometry (table 4.1 and d_p)."""

    def __init__(self, d2, a2, d4, dp):
        self.d2, self.a2, self.d4, self.dp = float(d2), float(a2), float(d4), float(dp)

    @classmethod
    def from_parameters(cls, params):
        """From model.RobotParameters (the thesis parameter file)."""
        return cls(params.s[1], params.a[1], params.s[3], params.tool_length)

    def _wrist_point(self, q1, q2, q23):
        """r of eq. 4.10."""
        c1, s1 = math.cos(q1), math.sin(q1)
        D2, A2, D4 = self.d2, self.a2, self.d4
        rho = D4 * math.sin(q23) + A2 * math.cos(q2)
        return (c1 * rho - s1 * D2, s1 * rho + c1 * D2, D4 * math.cos(q23) - A2 * math.sin(q2))

    def forward_kinematics(self, q):
        """Tool-tip position p (3,) in metres and hand orientation C06 (3x3), eqs. 4.7-4.10."""
        q1, q2, q3, q4, q5, q6 = _check_vector("q", q, 6)
        q23 = q2 + q3
        R = _rotation(q1, q23, q4, q5, q6)
        rx, ry, rz = self._wrist_point(q1, q2, q23)
        DP = self.dp
        p = np.array([rx + DP * R[0][2], ry + DP * R[1][2], rz + DP * R[2][2]])
        return p, np.array(R)

    def tip_position(self, q):
        """The tip position of ``forward_kinematics`` alone, as a tuple, bit for bit the same
        (its third column of C06 only): the simulator's physics substep. ``q``: six finite
        floats (unchecked: the caller's are)."""
        q1, q2, q23, q4, q5 = q[0], q[1], q[1] + q[2], q[3], q[4]
        c1, s1 = math.cos(q1), math.sin(q1)
        c23, s23 = math.cos(q23), math.sin(q23)
        c4, s4 = math.cos(q4), math.sin(q4)
        c5, s5 = math.cos(q5), math.sin(q5)
        w02, w12, w22 = c4 * s5, s4 * s5, c5
        rx, ry, rz = self._wrist_point(q1, q2, q23)
        DP = self.dp
        return (rx + DP * (c1 * c23 * w02 + -s1 * w12 + c1 * s23 * w22),
                ry + DP * (s1 * c23 * w02 + c1 * w12 + s1 * s23 * w22),
                rz + DP * (-s23 * w02 + 0.0 * w12 + c23 * w22))

    def wrist_position(self, q):
        """Wrist point r (3,) of eq. 4.10 (the intersection of the last three joint axes)."""
        q1, q2, q3, _, _, _ = _check_vector("q", q, 6)
        return np.array(self._wrist_point(q1, q2, q2 + q3))

    def jacobian(self, q, point="tip"):
        """6x6 Jacobian in frame 0, linear rows first (eqs. 4.11-4.15); point is 'tip' or 'wrist'.

        Column k: angular part J_ak = axis of joint k; linear part J_ak x (point - a point on the axis).
        """
        q1, q2, q3, q4, q5, _ = _check_vector("q", q, 6)
        if point not in ("tip", "wrist"):
            raise ValueError(f"point must be 'tip' or 'wrist', got {point!r}")
        q23 = q2 + q3
        c1, s1 = math.cos(q1), math.sin(q1)
        c2, s2 = math.cos(q2), math.sin(q2)
        c23, s23 = math.cos(q23), math.sin(q23)
        c4, s4 = math.cos(q4), math.sin(q4)
        c5, s5 = math.cos(q5), math.sin(q5)
        r = self._wrist_point(q1, q2, q23)
        D2, A2, DP = self.d2, self.a2, self.dp
        # A = Rz(q1) Ry(q23); joint axes: z0 = u3, z1 = z2 = Rz(q1) u2, z3 = A u3,
        # z4 = A Rz(q4) u2, z5 = A Rz(q4) Ry(q5) u3
        A = ((c1 * c23, -s1, c1 * s23), (s1 * c23, c1, s1 * s23), (-s23, 0.0, c23))

        def apply(v):
            return tuple(A[i][0] * v[0] + A[i][1] * v[1] + A[i][2] * v[2] for i in range(3))

        z5 = apply((c4 * s5, s4 * s5, c5))
        axes = ((0.0, 0.0, 1.0), (-s1, c1, 0.0), (-s1, c1, 0.0), (A[0][2], A[1][2], A[2][2]),
                apply((-s4, c4, 0.0)), z5)
        elbow = (c1 * A2 * c2 - s1 * D2, s1 * A2 * c2 + c1 * D2, -A2 * s2)
        origins = ((0.0, 0.0, 0.0), (0.0, 0.0, 0.0), elbow, r, r, r)
        x = (r[0] + DP * z5[0], r[1] + DP * z5[1], r[2] + DP * z5[2]) if point == "tip" else r
        columns = []
        for z, o in zip(axes, origins):
            dx, dy, dz = x[0] - o[0], x[1] - o[1], x[2] - o[2]
            columns.append((z[1] * dz - z[2] * dy, z[2] * dx - z[0] * dz, z[0] * dy - z[1] * dx,
                            *z))
        # built column-wise in Python (cheaper than 36 item writes), returned C-contiguous as before
        return np.ascontiguousarray(np.array(columns).T)

    def _arm_solutions(self, rx, ry, rz):
        """(q1, q2, q3) for the wrist point: up to 2 shoulder x 2 elbow branches."""
        D2, A2, D4 = self.d2, self.a2, self.d4
        rho_sq = rx * rx + ry * ry - D2 * D2
        if rho_sq < -_REACH_TOLERANCE:
            raise ValueError(
                f"wrist point ({rx:.4f}, {ry:.4f}, {rz:.4f}) is inside the shoulder offset cylinder "
                f"(radius {D2} m): unreachable")
        rho_abs = math.sqrt(max(rho_sq, 0.0))
        s3 = (rho_sq + rz * rz - A2 * A2 - D4 * D4) / (2.0 * A2 * D4)
        if abs(s3) > 1.0 + _REACH_TOLERANCE:
            distance = math.sqrt(max(rho_sq, 0.0) + rz * rz)
            raise ValueError(
                f"wrist point ({rx:.4f}, {ry:.4f}, {rz:.4f}) is out of reach: {distance:.4f} m from the "
                f"shoulder axis, the arm spans {abs(A2 - D4):.4f} to {A2 + D4:.4f} m")
        s3 = max(-1.0, min(1.0, s3))
        base = math.atan2(ry, rx)
        solutions = []
        for rho in (rho_abs, -rho_abs):
            q1 = base - math.atan2(D2, rho)
            for q3 in (math.asin(s3), math.pi - math.asin(s3)):
                # rho = A c2 + B s2, z = B c2 - A s2 with A = d4 s3 + a2, B = d4 c3
                a = D4 * math.sin(q3) + A2
                b = D4 * math.cos(q3)
                q2 = math.atan2(b * rho - a * rz, a * rho + b * rz)
                solutions.append((q1, q2, q3))
        return solutions

    def _solve(self, p, R, q_near):
        """All branches; p, q_near lists, R nested lists."""
        DP = self.dp
        rx, ry, rz = (p[0] - DP * R[0][2], p[1] - DP * R[1][2], p[2] - DP * R[2][2])
        out = []
        for q1, q2, q3 in self._arm_solutions(rx, ry, rz):
            q1, q2, q3 = _wrap_near(q1, q_near[0]), _wrap_near(q2, q_near[1]), _wrap_near(q3, q_near[2])
            for q4, q5, q6 in _wrist_solutions(R, q1, q2 + q3, q_near[3]):
                out.append((q1, q2, q3, _wrap_near(q4, q_near[3]), _wrap_near(q5, q_near[4]),
                            _wrap_near(q6, q_near[5])))
        return out

    def inverse_kinematics_all(self, p, R, q_near=None):
        """All analytic solutions (k, 6), k = 8 away from singularities (fewer at the wrist one)."""
        near = [0.0] * 6 if q_near is None else _check_vector("q_near", q_near, 6)
        return np.array(self._solve(_check_vector("p", p, 3), _check_rotation(R), near))

    def inverse_kinematics(self, p, R, q_near):
        """The branch nearest ``q_near``, angles wrapped to it.

        Nearest is decided in two stages, which is what the 1 kHz loop can afford: the shoulder/elbow
        branch nearest in joints 1-3, then the wrist branch nearest in joints 4-6 (sums of squared
        differences). Raises ValueError for unreachable poses or bad input; never returns NaN.
        """
        near = _check_vector("q_near", q_near, 6)
        p = _check_vector("p", p, 3)
        R = _check_rotation(R)
        DP = self.dp
        rx, ry, rz = (p[0] - DP * R[0][2], p[1] - DP * R[1][2], p[2] - DP * R[2][2])
        arm = _nearest(self._arm_solutions(rx, ry, rz), *near[:3])
        wrist = _nearest(_wrist_solutions(R, arm[0], arm[1] + arm[2], near[3]), *near[3:])
        return np.array(arm + wrist)
