# statics.py - static joint torques (the report's IDM, Gamma = Q(q) + J^T f_e) and servo margins.
#
# Gamma is what each actuator must supply to hold the arm still at q: N m for the revolute
# joints, N for the prismatic l2, positive along +z_{k-1}:
#     Gamma = dV/dq - J^T w,   V = G (sum_k m_k z_k + m_load z_tool)   (potential energy)
# with the links' masses and centres of mass (com_mm, in each link's own frame k) from
# shared_params.json, the payload a point mass at the tool point, and w = (F N, M N m) a
# wrench applied TO the tool BY the environment (base frame, at the tool point). The
# report writes Q = dP/dq with P = sum m g^T r = -V and f_e = the load, so its Gamma is
# this one with the sign flipped; the magnitudes agree: rotations 0, l2 = +22 mm and 200 g
# at the tool give +2.593 kgf cm at joint 3 (report: 2.59, below the MG92B's 3.1).
#
# Gravity is -z0, so the gravity part needs only the x and y of the axes, origins and
# centres of mass: per joint, the horizontal moment of the mass carried beyond it.
from math import cos, sin

KGF = 9.80665               # N in one kgf
NM_PER_KGFCM = 0.0980665    # N m in one kgf cm


class Statics:
    """Static torque model of an arm: masses, centres of mass and stall torques read once.

    arm: kinematics.Arm; params: the validated parameter dict it was built from.
    stall_kgfcm[i]: the stall torque (kgf cm) of joint i's servo at its rated voltage
    (servo_models[actuator].stall_torque_kgfcm), None for the l2 axis (no figure).

    >>> st = Statics(arm, params)
    >>> tau = st.torques(arm.to_internal((0, 22, 0, 0, 0, 0)), load_kg=0.2)
    >>> round(to_kgfcm(tau)[2], 2), round(st.margins(tau)[2], 2)
    (2.59, 0.51)
    """

    def __init__(self, arm, params):
        self.arm = arm
        self.G = float(params["gravity_m_s2"])
        self.payload_kg = float(params.get("payload_kg", 0.0))
        mass = [0.0] * 7        # index = link number 1..6
        com = [(0.0, 0.0, 0.0)] * 7
        for link in params["links"]:
            k = link["link"]
            mass[k] = float(link["mass_kg"])
            c = link["com_mm"]
            com[k] = (float(c[0]), float(c[1]), float(c[2]))
        self.mass = tuple(mass)
        self.com = tuple(com)
        # links 1 and 2 hang on vertical / horizontal-sliding axes: their weight loads no
        # joint (report: Q1 = Q2 = 0); they are kept for the sums all the same
        stall = []
        models = params["servo_models"]
        for j in params["joints"]:
            m = models.get(j.get("actuator", "")) if j["type"] == "revolute" else None
            stall.append(float(m["stall_torque_kgfcm"]) if m else None)
        self.stall_kgfcm = tuple(stall)

    def torques(self, q, load_kg=None, wrench=None):
        """Holding torques at q (rad, mm): a 6-tuple in N m (N for l2).

        load_kg: point mass at the tool (kg); None takes params' payload_kg. wrench:
        (fx, fy, fz N) or (fx, fy, fz N, mx, my, mz N m) applied to the tool by the
        environment, base frame; a hanging load m is the same as wrench (0, 0, -m G).
        Example: q = 0 with l2 = 22 mm, load_kg = 0.2 -> joint 3: +0.2543 N m
        (+2.593 kgf cm); joints 1 and 2: 0.
        """
        # Unrolled on purpose: TORQUE and the payload checks run on the board, where every
        # list, tuple or loop over frames allocates. In the report's notation (IDM) this is
        # Gamma = Q(q) + J^T f_e with the sign of Q = dP/dq, P = sum_k m_k g^T r_k, turned
        # (see the module comment): each Q_k is the horizontal moment about z_{k-1} of the
        # masses beyond joint k (r_k = 0T_k kr_k, built here from the frame axes x_k, z_k and
        # origins o_k of 0T_k), summed from the tool inwards, and J^T f_e is (z_{k-1} x
        # (p6 - o_{k-1})) . F + z_{k-1} . M per revolute joint, z1 . F for l2.
        if load_kg is None:
            load_kg = self.payload_kg
        arm = self.arm
        q1, l2, q3, q4, q5, q6 = q
        l2 += arm.d2
        c1 = cos(q1)
        s1 = sin(q1)
        c3 = cos(q3)
        s3 = sin(q3)
        c4 = cos(q4)
        s4 = sin(q4)
        c5 = cos(q5)
        s5 = sin(q5)
        L3 = arm.L3
        L4 = arm.L4
        mass = self.mass
        com = self.com
        # frame 3 columns (x, y components; z where needed): x3, y3 = z2, z3
        x3x = s1 * s3
        x3y = -c1 * s3
        x3z = c3
        y3x = c1
        y3y = s1
        z3x = -c3 * s1
        z3y = c1 * c3
        z3z = s3
        # frame 4: x4 = c4 x3 + s4 y3, y4 = -z3, z4 = -s4 x3 + c4 y3
        x4x = c4 * x3x + s4 * y3x
        x4y = c4 * x3y + s4 * y3y
        x4z = c4 * x3z
        z4x = c4 * y3x - s4 * x3x
        z4y = c4 * y3y - s4 * x3y
        z4z = -s4 * x3z
        # frame 5: x5 = c5 x4 + s5 z4 ... (y4 = -z3): x5 = c5 x4 - s5 z3, y5 = z4, z5 = s5 x4 + c5 z3
        x5x = c5 * x4x - s5 * z3x
        x5y = c5 * x4y - s5 * z3y
        z5x = s5 * x4x + c5 * z3x
        z5y = s5 * x4y + c5 * z3y
        z5z = s5 * x4z + c5 * z3z
        # origins: o2 = o3 = (-l2 s1, l2 c1, L1), o4 = o5 = o3 + L3 z3, o6 = o4 + L4 z5
        o2x = -l2 * s1
        o2y = l2 * c1
        o4x = o2x + L3 * z3x
        o4y = o2y + L3 * z3y
        o6x = o4x + L4 * z5x
        o6y = o4y + L4 * z5y
        # moments beyond each joint: M (kg), Mx, My (kg mm), from the tool inwards
        M = load_kg
        Mx = load_kg * o6x
        My = load_kg * o6y
        m = mass[6]
        if m:
            c = com[6]
            c6 = cos(q6)
            s6 = sin(q6)
            # x6 = c6 x5 + s6 y5, y6 = -s6 x5 + c6 y5, y5 = z4
            M += m
            Mx += m * (o6x + c[0] * (c6 * x5x + s6 * z4x) + c[1] * (c6 * z4x - s6 * x5x)
                       + c[2] * z5x)
            My += m * (o6y + c[0] * (c6 * x5y + s6 * z4y) + c[1] * (c6 * z4y - s6 * x5y)
                       + c[2] * z5y)
        # joint 6 (axis z5 through o5 = o4)
        t6 = z5x * (My - M * o4y) - z5y * (Mx - M * o4x)
        m = mass[5]
        if m:
            c = com[5]
            M += m
            Mx += m * (o4x + c[0] * x5x + c[1] * z4x + c[2] * z5x)
            My += m * (o4y + c[0] * x5y + c[1] * z4y + c[2] * z5y)
        # joint 5 (axis z4 through o4)
        t5 = z4x * (My - M * o4y) - z4y * (Mx - M * o4x)
        m = mass[4]
        if m:
            c = com[4]
            M += m
            Mx += m * (o4x + c[0] * x4x - c[1] * z3x + c[2] * z4x)
            My += m * (o4y + c[0] * x4y - c[1] * z3y + c[2] * z4y)
        # joint 4 (axis z3 through o3 = o2)
        t4 = z3x * (My - M * o2y) - z3y * (Mx - M * o2x)
        m = mass[3]
        if m:
            c = com[3]
            M += m
            Mx += m * (o2x + c[0] * x3x + c[1] * y3x + c[2] * z3x)
            My += m * (o2y + c[0] * x3y + c[1] * y3y + c[2] * z3y)
        # joint 3 (axis z2 = (c1, s1, 0) through o2)
        t3 = c1 * (My - M * o2y) - s1 * (Mx - M * o2x)
        # joint 2 (prismatic along z1 = (-s1, c1, 0)): horizontal, gravity does not load it;
        # joint 1 (axis z0 vertical): gravity has no moment about it
        G = self.G * 1e-3              # kg mm -> N m
        tau = [0.0, 0.0, G * t3, G * t4, G * t5, G * t6]
        if wrench is not None:
            fx, fy, fz = wrench[0], wrench[1], wrench[2]
            if len(wrench) > 3:
                mx, my, mz = wrench[3], wrench[4], wrench[5]
            else:
                mx = my = mz = 0.0
            # tool point p6 and the lever p6 - o for each revolute axis
            p6z = arm.L1 + L3 * s3 + L4 * z5z
            axes = ((0.0, 0.0, 1.0), None, (c1, s1, 0.0), (z3x, z3y, z3z),
                    (z4x, z4y, z4z), (z5x, z5y, z5z))
            orig = ((0.0, 0.0, 0.0), None, (o2x, o2y, arm.L1), (o2x, o2y, arm.L1),
                    (o4x, o4y, arm.L1 + L3 * s3), (o4x, o4y, arm.L1 + L3 * s3))
            for k in (0, 2, 3, 4, 5):
                z = axes[k]
                o = orig[k]
                rx = o6x - o[0]
                ry = o6y - o[1]
                rz = p6z - o[2]
                # (z x r) . F + z . M   (mm -> m on the lever)
                v = ((z[1] * rz - z[2] * ry) * fx + (z[2] * rx - z[0] * rz) * fy
                     + (z[0] * ry - z[1] * rx) * fz) * 1e-3
                tau[k] -= v + z[0] * mx + z[1] * my + z[2] * mz
            tau[1] -= -s1 * fx + c1 * fy
        return tuple(tau)

    def margins(self, tau):
        """Stall torque minus |torque| per joint, kgf cm (None for the l2 axis): > 0 means
        the servo holds. margins(torques(q_critical, 0.2))[2] -> 3.1 - 2.593 = 0.507."""
        out = []
        for i in range(6):
            s = self.stall_kgfcm[i]
            out.append(None if s is None else s - abs(tau[i]) / NM_PER_KGFCM)
        return tuple(out)


def to_kgfcm(tau, prismatic=1):
    """N m -> kgf cm for the revolute joints; N -> kgf for the prismatic joint (index
    prismatic). to_kgfcm((0, 0, 0.2543, 0, 0, 0))[2] -> 2.593."""
    return tuple(tau[i] / KGF if i == prismatic else tau[i] / NM_PER_KGFCM for i in range(6))
