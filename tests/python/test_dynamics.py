"""servoloop.dynamics against Pinocchio (PyPI ``pin``) as the independent peer.

Models: a 2-link planar arm (point masses and uniform rods, joints about z, gravity -y) and the
6-coordinate arm tests/data/urdf/mixed6.urdf (revolute aligned/unaligned, prismatic, continuous,
fixed). Both libraries parse the same URDF text independently. Agreement is to 1e-12 relative:
max|ours - pin| <= 1e-12 * max(1, max|pin|). Pinocchio models a continuous joint as (cos, sin);
``pin_q`` converts our single angle.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

pin = pytest.importorskip("pinocchio")
from servoloop import dynamics as dyn  # noqa: E402
from servoloop._core import ConfigError  # noqa: E402

URDF = Path(__file__).resolve().parents[1] / "data" / "urdf"
TOL = 1e-12
STATES = 10


def close(ours, ref, tol=TOL):
    ours, ref = np.asarray(ours), np.asarray(ref)
    assert ours.shape == ref.shape
    err = np.max(np.abs(ours - ref))
    assert err <= tol * max(1.0, np.max(np.abs(ref))), f"max error {err:.3e}"


def planar_urdf(kind: str, l1=1.0, l2=0.8, m1=2.0, m2=1.5) -> str:
    """Point masses at the link ends, or uniform rods (inertia m l^2 / 12 about the centre)."""

    def inertial(m, length):
        if kind == "point":
            return f'<inertial><origin xyz="{length} 0 0"/><mass value="{m}"/><inertia ixx="0" ixy="0" ixz="0" iyy="0" iyz="0" izz="0"/></inertial>'
        i = m * length**2 / 12
        return (f'<inertial><origin xyz="{length / 2} 0 0"/><mass value="{m}"/>'
                f'<inertia ixx="0" ixy="0" ixz="0" iyy="{i!r}" iyz="0" izz="{i!r}"/></inertial>')

    return f"""<robot name="planar_{kind}">
      <link name="base_link"/>
      <joint name="shoulder" type="revolute"><parent link="base_link"/><child link="upper"/>
        <axis xyz="0 0 1"/><limit lower="-3" upper="3" velocity="5" effort="50"/></joint>
      <link name="upper">{inertial(m1, l1)}</link>
      <joint name="elbow" type="revolute"><parent link="upper"/><child link="fore"/>
        <origin xyz="{l1} 0 0"/><axis xyz="0 0 1"/><limit lower="-3" upper="3" velocity="5" effort="30"/></joint>
      <link name="fore">{inertial(m2, l2)}</link>
      <joint name="tip_mount" type="fixed"><parent link="fore"/><child link="tip"/><origin xyz="{l2} 0 0"/></joint>
      <link name="tip"/>
    </robot>"""


class Pair:
    """Our model and Pinocchio's, parsed from the same text."""

    def __init__(self, text: str, gravity=(0.0, 0.0, -9.81)):
        self.ours = dyn.Model.from_urdf(text)
        self.pin = pin.buildModelFromXML(text)
        self.ours.gravity = np.array(gravity)
        self.pin.gravity.linear = np.array(gravity)
        self.data = self.pin.createData()
        assert self.ours.nv == self.pin.nv
        assert self.ours.joint_names == [self.pin.names[i] for i in range(1, self.pin.njoints)]

    def pin_q(self, q):
        out = np.zeros(self.pin.nq)
        for j, joint in enumerate(self.pin.joints[1:]):
            if joint.nq == 2:  # continuous: (cos, sin)
                out[joint.idx_q:joint.idx_q + 2] = np.cos(q[j]), np.sin(q[j])
            else:
                out[joint.idx_q] = q[j]
        return out

    def states(self, seed):
        rng = np.random.default_rng(seed)
        n = self.ours.nv
        for _ in range(STATES):
            yield rng.uniform(-np.pi, np.pi, n) * 0.8, rng.uniform(-3, 3, n), rng.uniform(-10, 10, n)


@pytest.fixture(params=["point", "rod", "mixed6", "mixed6_flipped"])
def pair(request):
    if request.param == "mixed6":
        return Pair((URDF / "mixed6.urdf").read_text())
    if request.param == "mixed6_flipped":
        # The coordinate axes negated (-z, -y, -x): our fast path for axes on +-e_k against Pinocchio.
        text = (URDF / "mixed6.urdf").read_text()
        for axis, flipped in (('"0 0 1"', '"0 0 -1"'), ('"0 1 0"', '"0 -1 0"'), ('"1 0 0"', '"-1 0 0"')):
            assert axis in text
            text = text.replace(axis, flipped)
        return Pair(text)
    return Pair(planar_urdf(request.param), gravity=(0.0, -9.81, 0.0))


def test_mass_matrix_gravity_and_nonlinear_effects(pair):
    for q, qd, _ in pair.states(1):
        pq = pair.pin_q(q)
        m_pin = pin.crba(pair.pin, pair.data, pq)
        m_pin = np.triu(m_pin) + np.triu(m_pin, 1).T
        close(dyn.crba(pair.ours, q), m_pin)
        close(dyn.gravity(pair.ours, q), pin.computeGeneralizedGravity(pair.pin, pair.data, pq))
        close(dyn.nonlinear_effects(pair.ours, q, qd), pin.nonLinearEffects(pair.pin, pair.data, pq, qd))


def test_rnea_and_aba(pair):
    for q, qd, qdd in pair.states(2):
        pq = pair.pin_q(q)
        tau = pin.rnea(pair.pin, pair.data, pq, qd, qdd)
        close(dyn.rnea(pair.ours, q, qd, qdd), tau)
        close(dyn.aba(pair.ours, q, qd, tau), pin.aba(pair.pin, pair.data, pq, qd, tau))


def test_coriolis_matrix_equals_pinocchio_and_is_christoffel(pair):
    h = 1e-6
    n = pair.ours.nv
    for q, qd, _ in pair.states(3):
        pq = pair.pin_q(q)
        c = dyn.coriolis_matrix(pair.ours, q, qd)
        close(c, pin.computeCoriolisMatrix(pair.pin, pair.data, pq, qd))
        close(c @ qd, pin.nonLinearEffects(pair.pin, pair.data, pq, qd) -
              pin.computeGeneralizedGravity(pair.pin, pair.data, pq))
        # Christoffel symbols of the first kind from central differences of Pinocchio's M.
        dm = []
        for k in range(n):
            e = np.zeros(n)
            e[k] = h
            plus = pin.crba(pair.pin, pair.data, pin.integrate(pair.pin, pq, e)).copy()
            minus = pin.crba(pair.pin, pair.data, pin.integrate(pair.pin, pq, -e)).copy()
            sym = lambda m: np.triu(m) + np.triu(m, 1).T  # noqa: E731
            dm.append((sym(plus) - sym(minus)) / (2 * h))
        dm = np.array(dm)  # dm[k] = dM/dq_k
        # gamma[i, j, k] = (dM_ij/dq_k + dM_ik/dq_j - dM_jk/dq_i) / 2
        gamma = 0.5 * (np.einsum("kij->ijk", dm) + np.einsum("jik->ijk", dm) - np.einsum("ijk->ijk", dm))
        close(c, gamma @ qd, tol=1e-7)
        m_dot = np.einsum("kij,k->ij", dm, qd)
        skew = m_dot - 2 * c
        close(skew + skew.T, np.zeros((n, n)), tol=1e-7)
        assert np.max(np.abs(skew)) > 1e-3  # the check above is not vacuous


def test_forward_kinematics_and_jacobians(pair):
    names = pair.ours.link_names
    for q, _, _ in pair.states(4):
        pq = pair.pin_q(q)
        pin.framesForwardKinematics(pair.pin, pair.data, pq)
        placements = dyn.forward_kinematics(pair.ours, q)
        for name, ours in zip(names, placements):
            fid = pair.pin.getFrameId(name)
            close(ours, pair.data.oMf[fid].homogeneous)
            j_pin = pin.computeFrameJacobian(pair.pin, pair.data, pq, fid, pin.LOCAL_WORLD_ALIGNED)
            close(dyn.frame_jacobian(pair.ours, q, name), j_pin)


def test_computed_torque_reproduces_the_commanded_acceleration(pair):
    n = pair.ours.nv
    kp, kd = np.full(n, 64.0), np.full(n, 16.0)
    ct = dyn.ComputedTorque(pair.ours, kp, kd)
    rng = np.random.default_rng(5)
    for q, qd, qdd_d in pair.states(5):
        q_d, qd_d = q + rng.uniform(-0.2, 0.2, n), qd + rng.uniform(-0.5, 0.5, n)
        tau = ct.update(q, qd, q_d, qd_d, qdd_d)
        commanded = qdd_d + kd * (qd_d - qd) + kp * (q_d - q)
        close(pin.aba(pair.pin, pair.data, pair.pin_q(q), qd, tau), commanded, tol=1e-11)


def test_scalar_gains_broadcast_to_every_joint(pair):
    # ComputedTorque(model, kp=100.0, kd=20.0) means those gains on every joint, as Pid's options do.
    n = pair.ours.nv
    states = list(pair.states(3))
    for cls in (dyn.ComputedTorque, dyn.GravityPd):
        scalar = cls(pair.ours, kp=100.0, kd=20.0)
        arrays = cls(pair.ours, np.full(n, 100.0), np.full(n, 20.0))
        for q, qd, qdd_d in states:
            args = (q, qd, q + 0.1, qd - 0.2, qdd_d)[: 5 if cls is dyn.ComputedTorque else 4]
            assert np.array_equal(scalar.update(*args), arrays.update(*args))
        with pytest.raises(ConfigError, match=f"kd has {n + 1} entries, expected a number or {n}"):
            cls(pair.ours, 100.0, np.ones(n + 1))
    g = lambda x: np.eye(2)  # noqa: E731
    f = lambda x: np.zeros(2)  # noqa: E731
    one = dyn.FeedbackLinearization(2, 2, f=f, g=g, u_max=1.5)
    each = dyn.FeedbackLinearization(2, 2, f=f, g=g, u_max=[1.5, 1.5])
    v = np.array([3.0, -0.5])
    assert np.array_equal(one.update(np.zeros(2), v), each.update(np.zeros(2), v))
    assert one.status == dyn.LinearizationStatus.saturated


def test_model_built_in_code_equals_the_urdf():
    m = dyn.Model("base_link")
    rod = lambda mass, length: np.diag([0.0, mass * length**2 / 12, mass * length**2 / 12])  # noqa: E731
    m.add_link("upper", "base_link", "shoulder", axis=[0, 0, 1], mass=2.0, com=[0.5, 0, 0], inertia=rod(2.0, 1.0))
    m.add_link("fore", "upper", "elbow", xyz=[1.0, 0, 0], axis=[0, 0, 1], mass=1.5, com=[0.4, 0, 0],
               inertia=rod(1.5, 0.8))
    m.gravity = np.array([0.0, -9.81, 0.0])
    p = Pair(planar_urdf("rod"), gravity=(0.0, -9.81, 0.0))
    for q, qd, qdd in p.states(6):
        close(dyn.rnea(m, q, qd, qdd), pin.rnea(p.pin, p.data, q, qd, qdd))


def test_limits_and_errors():
    m = dyn.Model.from_urdf_file(str(URDF / "mixed6.urdf"))
    ref = pin.buildModelFromUrdf(str(URDF / "mixed6.urdf"))
    close(m.effort_limits, ref.effortLimit)
    close(m.velocity_limits, ref.velocityLimit)
    assert m.joint_types[3] == dyn.JointType.continuous
    assert m.lower_limits[2] == -0.1 and m.upper_limits[2] == 0.25
    with pytest.raises(ConfigError, match="nv = 6"):
        dyn.rnea(m, np.zeros(5), np.zeros(6), np.zeros(6))
    with pytest.raises(ConfigError, match="no link 'nope'"):
        dyn.frame_jacobian(m, np.zeros(6), "nope")
    with pytest.raises(ConfigError, match="joint 'j': type 'floating' is not supported"):
        dyn.Model.from_urdf("<robot name='r'><link name='a'/><link name='b'/>"
                            "<joint name='j' type='floating'><parent link='a'/><child link='b'/></joint></robot>")


def test_feedforward_interface_through_the_trajectory_toolkit():
    from servoloop import trajectory

    m = dyn.Model.from_urdf_file(str(URDF / "mixed6.urdf"))
    q, qd, qdd = np.linspace(-1, 1, 6), np.linspace(1, -1, 6), np.full(6, 0.5)
    u = trajectory.feedforward(dyn.RigidBodyDynamics(m), q, qd, qdd)
    close(u, dyn.rnea(m, q, qd, qdd))


def test_two_joint_robot_feedback_linearization_and_its_singularity():
    """The discussion's M(theta) = diag(m th1^2, m th2^2): u = M v away from theta = 0, and a
    zero torque with status 'singular' (never NaN) where an angle is zero."""
    m = 2.0
    fl = dyn.FeedbackLinearization(
        4, 2, f=lambda x: np.zeros(2), g=lambda x: np.diag([1 / (m * x[0] ** 2), 1 / (m * x[2] ** 2)]))
    u = fl.update(np.array([1.0, 0.0, 2.0, 0.0]), np.array([0.5, -1.0]))
    assert fl.status == dyn.LinearizationStatus.ok
    close(u, [m * 1.0 * 0.5, m * 4.0 * -1.0])
    with np.errstate(divide="ignore"):
        u = fl.update(np.array([0.0, 0.0, 1.0, 0.0]), np.array([1.0, 1.0]))
    assert fl.status == dyn.LinearizationStatus.singular
    assert np.all(u == 0.0)


def test_feedback_linearization_reraises_python_errors():
    def broken(x):
        raise RuntimeError("model failed")

    fl = dyn.FeedbackLinearization(2, 1, f=broken, g=lambda x: np.eye(1))
    with pytest.raises(RuntimeError, match="model failed"):
        fl.update(np.zeros(2), np.zeros(1))
    fl2 = dyn.FeedbackLinearization(2, 1, f=lambda x: np.zeros(1), g=lambda x: np.eye(1))
    close(fl2.update(np.zeros(2), np.array([3.0])), [3.0])
