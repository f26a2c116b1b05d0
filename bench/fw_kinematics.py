# fw_kinematics.py - benchmark of fk, ik (all solutions) and jacobian on random poses.
import benchkit
import kinematics
import params

arm = kinematics.Arm(params.load("shared_params.json"))
rnd = benchkit.lcg(42)
N = benchkit.cases(1000)
qs = []
for _ in range(N):
    qs.append(tuple(arm.lo[i] + (arm.hi[i] - arm.lo[i]) * rnd() for i in range(6)))
poses = [arm.fk(q) for q in qs]

benchkit.measure("fk", arm.fk, [(q,) for q in qs], target_us=8)
benchkit.measure("ik", arm.ik, poses, target_us=15, target_bytes=6144, cpython_target_us=10)
benchkit.measure("jacobian", arm.jacobian, [(q,) for q in qs], target_us=15)
