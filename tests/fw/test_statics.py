# test_statics.py - static torques: the report's 2.59 kgf cm, finite differences of the
# potential energy, the wrench term against Arm.jacobian, margins.
import statics
import tol
from fwtest import arm, close, params, random_q, rng, uniform

G = 9.81


def model():
    return statics.Statics(arm(), params())


def potential(a, p, q, load_kg):
    # V = sum m G z (J), centres of mass placed with Arm.frames (independent of statics.py)
    fr = a.frames(q)
    V = 0.0
    for link in p["links"]:
        R, o = fr[link["link"]]
        c = link["com_mm"]
        z = o[2] + R[2][0] * c[0] + R[2][1] * c[1] + R[2][2] * c[2]
        V += link["mass_kg"] * p["gravity_m_s2"] * z * 1e-3
    return V + load_kg * p["gravity_m_s2"] * fr[6][1][2] * 1e-3


def test_report_golden_case():
    a = arm()
    st = model()
    tau = st.torques(a.to_internal((0, 22, 0, 0, 0, 0)), load_kg=0.2)
    kg = statics.to_kgfcm(tau)
    close(kg[2], 2.5926, 5e-4, "joint 3 kgf cm")        # report: 2.59
    assert kg[2] < st.stall_kgfcm[2] == 3.1
    close(st.margins(tau)[2], 3.1 - 2.5926, 5e-4, "margin")
    close(tau[0], 0.0, 1e-12, "Q1 = 0")
    close(tau[1], 0.0, 1e-12, "Q2 = 0")
    assert st.margins(tau)[1] is None
    assert st.stall_kgfcm == (8.5, None, 3.1, 3.1, 3.1, 3.1)


def test_gravity_part_is_the_gradient_of_the_potential():
    a = arm()
    p = params()
    # give link 6 a mass too, so every branch of the sum is exercised
    p["links"][3]["mass_kg"] = 0.02
    p["links"][3]["com_mm"] = [3.0, -2.0, 10.0]
    st = statics.Statics(a, p)
    r = rng(8)
    mass = sum(link["mass_kg"] for link in p["links"])
    for _ in range(25):
        q = random_q(r, a)
        m = uniform(r, 0.0, 0.3)
        tau = st.torques(q, load_kg=m)
        # V = G sum m z: |d3V/dq3| <= G M LAMBDA (J per rad^3); its rounding is each z's,
        # an fk-type position (FK_MM), plus the sum's (docs/float32.md, "Statics")
        M = mass + m
        scale = 9.81e-3 * M * tol.LAMBDA
        h, e = tol.fd(scale, 9.81e-3 * M * tol.FK_MM + tol.n_u(8, scale))
        for k in range(6):
            qp = list(q)
            qm = list(q)
            qp[k] += h
            qm[k] -= h
            g = (potential(a, p, qp, m) - potential(a, p, qm, m)) / (qp[k] - qm[k])
            lim = e + tol.statics_nm(M)
            if k == 1:
                g *= 1e3        # per mm -> per m: N
                lim *= 1e3
            close(tau[k], g, lim, "dV/dq%d" % (k + 1))


def test_wrench_term_is_minus_J_transpose_w():
    a = arm()
    p = params()
    for link in p["links"]:
        link["mass_kg"] = 0.0
    st = statics.Statics(a, p)
    r = rng(9)
    for _ in range(25):
        q = random_q(r, a)
        w = tuple(uniform(r, -2.0, 2.0) for _ in range(6))
        tau = st.torques(q, load_kg=0.0, wrench=w)
        J = a.jacobian(q)
        # both sides round: statics' wrench part, and J's entries (JAC_V mm, JAC_W) times w
        f = 2.0 * 1.7320508
        e = tol.statics_nm(0.0, f, f) + tol.JAC_V * 1e-3 * f + tol.JAC_W * f + tol.n_u(6, f)
        for k in range(6):
            lin = 1.0 if k == 1 else 1e-3            # mm/rad -> m/rad
            want = -(sum(J[i][k] * w[i] for i in range(3)) * lin
                     + sum(J[3 + i][k] * w[3 + i] for i in range(3)))
            close(tau[k], want, e * (1e3 if k == 1 else 1.0), "J^T w %d" % k)
        # force only (3 numbers) is the same as a zero moment: the same sums plus exact zeros
        close(st.torques(q, 0.0, w[:3]), st.torques(q, 0.0, w[:3] + (0.0, 0.0, 0.0)), 0.0, "f")


def test_load_mass_equals_its_weight_as_a_wrench():
    a = arm()
    st = model()
    r = rng(10)
    mass = 0.2 + sum(link["mass_kg"] for link in params()["links"])
    # the gravity sums and the wrench path, each within its own rounding
    e = tol.statics_nm(mass) + tol.statics_nm(0.0, 0.2 * G)
    for _ in range(20):
        q = random_q(r, a)
        close(st.torques(q, load_kg=0.2), st.torques(q, 0.0, (0.0, 0.0, -0.2 * G)), e, "m g")


def test_payload_default_and_units():
    a = arm()
    p = params()
    p["payload_kg"] = 0.2
    st = statics.Statics(a, p)
    q = a.to_internal((0, 22, 0, 0, 0, 0))
    close(st.torques(q), st.torques(q, load_kg=0.2), 1e-15, "payload_kg default")
    kg = statics.to_kgfcm((1.0, 9.80665, 0.0980665, 0.0, 0.0, 0.0))
    # one division each side; mpy-cross folds 1.0 / 0.0980665 in double, then rounds it once
    close(kg[:3], (1.0 / 0.0980665, 1.0, 1.0), tol.n_u(2, 10.2), "kgf cm, kgf for l2")


def test_arm_pointing_up_loads_no_elbow():
    # q3 = 90 deg: the forearm is vertical, the load's weight passes through joint 3's axis
    a = arm()
    st = model()
    tau = st.torques(a.to_internal((0, 0, 90, 0, 0, 0)), load_kg=0.2)
    assert abs(tau[2]) < 0.01 * st.torques(a.to_internal((0, 0, 0, 0, 0, 0)), 0.2)[2]
