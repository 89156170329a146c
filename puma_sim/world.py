"""PyBullet world of a robot (the thesis PUMA 560 by default): arm, compliant surfaces, wrist F/T
sensor (ROS-free).

Units: SI throughout (m, rad, s, kg, N, N m). Frame ``world`` is thesis frame 0.

Physics
    The robot model's URDF (``config/puma560.urdf`` for the thesis PUMA; the same file the
    model's dynamics use) is loaded with its own inertias
    (``URDF_USE_INERTIA_FROM_FILE``); link and joint damping are zeroed, the default velocity
    motors are disabled and every step applies pure ``TORQUE_CONTROL`` for one fixed time step.
    The URDF's +-2 pi joint limits get a zero limit force and PyBullet's joint-speed clamp is
    raised out of reach: the thesis arm has no stops, no friction and no speed limit.

Contact (thesis section 4.2)
    No PyBullet collision is involved. Each step the tool tip's interference delta into every
    surface box (``puma_force_control.geometry``) gives a normal force
        F_n = max(0, k_SE delta + c d(delta)/dt),   k_SE = 1 / (1/k_E + 1/k_S)        (eq. 4.16)
    (sensor and environment springs in series), plus, if ``friction_coefficient`` mu > 0, a
    Coulomb-like tangential force of magnitude mu F_n against the tip's sliding velocity, smoothed
    below ``friction_smoothing_velocity``. At the inside corner of the discontinuous surface both
    boxes are penetrated and their forces add. The static force is therefore exactly
    k_SE * interference.

    Defaults: k_S = 5000 N/m, k_E = 1e6 N/m, so k_SE = 4975 N/m ~ k_S, as the thesis assumes
    (k_E >> k_S). The thesis' 15 N is then 3.0 mm of interference: small against the paths, large
    enough to resolve. The contact mode (the arm's effective mass at the tip along u1 is 2-5 kg
    at the task poses) is then sqrt(k_SE / m) = 30-48 rad/s: slower than the wn = 50 rad/s joint
    loop, so the inner loop can follow it; the substeps resolve it finely (Timing).

Sign conventions
    F (``SimState.contact_force``) is the force the tool applies to the environment, in world:
    +15 N along u1 presses the wall x = 0.6 m. The environment pushes the tip with -F.

    The F/T sensor sits at the wrist flange (frame ``ft_sensor``, the model's sensor link, its axes).
    Like a real one it reports the wrench the tool exerts on the sensor, in its own axes, torques
    about its origin. The tool (mass m_t, centre of mass c from the sensor origin, treated as a
    point mass) moves with the hand; Newton for the tool gives
        f_s (world) = m_t (g - a_c) - F
        t_s (world) = c_w x m_t (g - a_c) - d_w x F
    with a_c the tool's centre-of-mass acceleration over the last step, c_w = R c and d_w = R d
    (d: sensor origin -> tool tip), R = C06. At rest out of contact the reading is the tool's
    weight (m_t g rotated into the sensor frame); ``puma_force_control.force_sensing`` inverts
    it, inertial part included. Optional: Gaussian noise of standard deviation ``noise_std`` on all six
    components (N, N m), then a first-order low-pass at ``lowpass_hz``.

Timing: three clocks
    * The step, 1 / rate_hz: state k is at t_k = k / rate_hz (the stamps, /clock's grid).
    * The control period (``control_period``, a whole number of steps): ``step_control(tau)``
      holds tau for it (the zero-order hold of a digital servo, which is what limits the force
      gains: thesis section 5.1) and returns the state at its end. ``step(tau)`` is one step.
    * The physics substep, 1 / (rate_hz physics_substeps): PyBullet's semi-implicit Euler step.
      Under a held torque it moves the position by T^2 u / m (N + 1) / (2 N) over N substeps
      instead of the exact T^2 u / (2 m): at N = 1 the sampled loop's response inside a period
      is off by a factor of two, which moves every stability boundary. ``physics_substeps`` is
      chosen by the convergence study (docs/convergence.md); nothing above the world sees it.
    A substep does only what changes within the period: the contact force from the tip's
    position (its velocity only where contact damping or friction needs it), the held torque,
    the external force, the PyBullet step. The full state (twist, the tool's acceleration, the
    F/T sensor model) is computed once, at the end of ``step`` or ``step_control``; the tool's
    acceleration is then the mean over that interval. ``reset`` keeps the clock.
"""
import math
from dataclasses import dataclass

import numpy as np

from puma_force_control import geometry
from puma_force_control.rotations import matrix_to_quaternion
from puma_sim.quiet_pybullet import pybullet as p

# PyBullet's link poses come in single precision; the URDF and the model's kinematics must agree
# to within that (a mismatch means a stale URDF).
MODEL_AGREEMENT = 1e-6  # m
# Above this joint speed (rad/s) the state is taken as diverged. A PUMA joint stays below 10 rad/s;
# only a blown-up integration, or a controller saturating the light wrist (joint 6: 1e-4 kg m^2,
# 21 N m gives 200 rad/s in 1 ms) for several steps, gets there.
DIVERGENCE_SPEED = 1.0e3
# PyBullet clamps joint speeds (default 100 rad/s): moved beyond the divergence check, where it
# cannot hide a blow-up.
PYBULLET_SPEED_CLAMP = 10.0 * DIVERGENCE_SPEED


_ZERO3 = (0.0, 0.0, 0.0)
# PyBullet steps per step: the convergence study's choice (docs/convergence.md), the smallest
# number whose stability boundaries move < 5 % and steady forces < 1 % at twice as many
PHYSICS_SUBSTEPS = 16


class PhysicsDivergence(RuntimeError):
    """The physics produced a non-finite or runaway state; the world must be reset."""


@dataclass(frozen=True)
class ContactParameters:
    """The compliant contact of thesis section 4.2."""

    sensor_stiffness: float = geometry.SENSOR_STIFFNESS            # k_S (N/m)
    environment_stiffness: float = geometry.ENVIRONMENT_STIFFNESS  # k_E (N/m)
    damping: float = 0.0                    # c on the interference rate (N s/m)
    friction_coefficient: float = 0.0       # mu; the thesis has no dry friction
    friction_smoothing_velocity: float = 0.01  # m/s: below it friction grows linearly with speed

    def __post_init__(self):
        for name in ("sensor_stiffness", "environment_stiffness", "friction_smoothing_velocity"):
            if not getattr(self, name) > 0.0 or not math.isfinite(getattr(self, name)):
                raise ValueError(f"{name} must be positive and finite, got {getattr(self, name)}")
        for name in ("damping", "friction_coefficient"):
            if not getattr(self, name) >= 0.0 or not math.isfinite(getattr(self, name)):
                raise ValueError(f"{name} must be >= 0 and finite, got {getattr(self, name)}")

    @property
    def stiffness(self) -> float:
        """k_SE of eq. 4.16: sensor and environment in series."""
        return 1.0 / (1.0 / self.environment_stiffness + 1.0 / self.sensor_stiffness)


@dataclass(frozen=True)
class SensorParameters:
    """Imperfections of the wrist F/T sensor (all off by default: the thesis' sensor is ideal).

    ``bias``: a constant offset of the reading (fx, fy, fz in N, tx, ty, tz in N m, sensor frame),
    as a real strain-gauge sensor reads after mounting; ``drift_rate``: its slow change (N/s,
    N m/s per component), linear in the time passed to ``WristSensor.measure``. Linear, not a
    first-order thermal approach: over a task of seconds to minutes a thermal drift (time
    constant of tens of minutes) is its first-order term, one number per component that a test
    can predict; the reading's offset at time t is ``bias + drift_rate * t``.
    """

    noise_std: float = 0.0   # Gaussian noise per component (N, N m)
    lowpass_hz: float = 0.0  # first-order low-pass cut-off (Hz); 0 = off
    seed: int = 0            # of the noise generator: a seeded run is reproducible
    bias: tuple = (0.0,) * 6        # N, N m (sensor frame)
    drift_rate: tuple = (0.0,) * 6  # N/s, N m/s (sensor frame)

    def __post_init__(self):
        if not self.noise_std >= 0.0 or not self.lowpass_hz >= 0.0:
            raise ValueError("noise_std and lowpass_hz must be >= 0")
        for name in ("bias", "drift_rate"):
            value = tuple(float(v) for v in getattr(self, name))
            if len(value) != 6 or not all(math.isfinite(v) for v in value):
                raise ValueError(f"{name} must be 6 finite values (fx, fy, fz in N, tx, ty, tz "
                                 f"in N m), got {getattr(self, name)}")
            object.__setattr__(self, name, value)

    def offset(self, time) -> np.ndarray:
        """The reading's offset (6,) at ``time`` (s): bias + drift_rate * time."""
        return np.asarray(self.bias) + np.asarray(self.drift_rate) * float(time)


@dataclass(frozen=True)
class SimState:
    """A snapshot of the world at one step (arrays are fresh copies)."""

    step: int
    time: float                # s, = step / rate_hz
    q: np.ndarray              # joint positions (rad)
    qd: np.ndarray             # joint velocities (rad/s)
    tau: np.ndarray            # torques applied in the step that led here (N m), zero after reset
    tip_position: np.ndarray   # world (m)
    tip_velocity: np.ndarray   # world (m/s)
    tip_rotation: np.ndarray   # C06, hand axes in world
    contact_force: np.ndarray  # F, tool on environment, world (N); acts at the tip
    ft_force: np.ndarray       # F/T reading, sensor frame (N)
    ft_torque: np.ndarray      # F/T reading about the sensor origin, sensor frame (N m)

    @property
    def in_contact(self) -> bool:
        return bool(self.contact_force.any())


def contact_force(surfaces, contact: ContactParameters, position, velocity) -> np.ndarray:
    """F (tool on environment, world) for a tip at ``position`` moving at ``velocity``."""
    return np.array(contact_force_tuple(surfaces, contact, position, velocity))


def contact_force_tuple(surfaces, contact: ContactParameters, position, velocity) -> tuple:
    """``contact_force`` on plain floats (3-sequences in, a 3-tuple out): the physics substep's
    form, where numpy's per-call cost on 3-vectors is larger than the arithmetic."""
    fx = fy = fz = 0.0
    for surface in surfaces:
        depth = surface.penetration(position)
        if depth <= 0.0:
            continue
        nx, ny, nz = surface.unit_normal
        vx, vy, vz = velocity[0], velocity[1], velocity[2]
        normal_speed = vx * nx + vy * ny + vz * nz  # = -d(depth)/dt
        pressure = max(0.0, contact.stiffness * depth - contact.damping * normal_speed)
        # the tool pushes the surface against its outward normal
        fx, fy, fz = fx - pressure * nx, fy - pressure * ny, fz - pressure * nz
        if contact.friction_coefficient > 0.0:
            sx, sy, sz = vx - normal_speed * nx, vy - normal_speed * ny, vz - normal_speed * nz
            speed = math.sqrt(sx * sx + sy * sy + sz * sz
                              + contact.friction_smoothing_velocity ** 2)
            # the tool drags the surface along: on the robot the friction opposes sliding
            drag = contact.friction_coefficient * pressure / speed
            fx, fy, fz = fx + drag * sx, fy + drag * sy, fz + drag * sz
    return fx, fy, fz


class WristSensor:
    """The F/T sensor model: rigid-tool Newton balance, optional bias and drift, noise and
    low-pass (the offset and the noise enter before the sensor's own filter, as in a real one)."""

    def __init__(self, params: SensorParameters, dt, tool_mass, tool_com, gravity):
        self.params = params
        self.tool_mass = float(tool_mass)
        self.tool_com = np.asarray(tool_com, float)        # c, sensor frame
        self.gravity = np.array([0.0, 0.0, -float(gravity)])
        self._rng = np.random.default_rng(params.seed)
        self._alpha = 1.0 - math.exp(-2.0 * math.pi * params.lowpass_hz * dt)
        self._filtered = None
        self._offset = params.bias != (0.0,) * 6 or params.drift_rate != (0.0,) * 6

    def reset(self):
        self._filtered = None

    def measure(self, rotation, tip_offset, com_acceleration, force, time=0.0):
        """(force, torque) in the sensor frame; ``tip_offset`` d in the sensor frame; ``time``
        (s, sim time) sets the drift."""
        inertial = self.tool_mass * (self.gravity - com_acceleration)
        f_world = inertial - force
        t_world = _cross(rotation @ self.tool_com, inertial) - _cross(rotation @ tip_offset, force)
        reading = np.concatenate((rotation.T @ f_world, rotation.T @ t_world))
        if self._offset:
            reading += self.params.offset(time)
        if self.params.noise_std > 0.0:
            reading += self._rng.normal(0.0, self.params.noise_std, 6)
        if self.params.lowpass_hz > 0.0:
            if self._filtered is None:
                self._filtered = reading
            else:
                self._filtered = self._filtered + self._alpha * (reading - self._filtered)
            reading = self._filtered
        return reading[:3].copy(), reading[3:].copy()


@dataclass
class _Kinematics:
    """The tool tip's world pose and twist."""

    position: np.ndarray
    rotation: np.ndarray
    velocity: np.ndarray
    angular_velocity: np.ndarray


class SimWorld:
    """The PUMA in PyBullet on the thesis surfaces; ``step(tau)`` advances one fixed step.

    Usable in-process (benchmarks, experiments) or behind ``puma_sim.node``. Several worlds may
    live in one process: every PyBullet call names this world's physics client.
    """

    def __init__(self, model=None, *, rate_hz=1000.0, control_period=None,
                 physics_substeps=PHYSICS_SUBSTEPS,
                 surfaces=(), contact=ContactParameters(), sensor=SensorParameters(),
                 torque_limits=None, initial_joint_positions=None, gui=False):
        """``model``: a robot model (robots.RobotModel; default the thesis PUMA): its URDF, joint
        names, tip and sensor links, tool, torque limits and start pose. ``physics_substeps``:
        PyBullet steps per step (module docstring, Timing)."""
        if not rate_hz > 0.0:
            raise ValueError(f"rate_hz must be positive, got {rate_hz}")
        if isinstance(physics_substeps, bool) or int(physics_substeps) != physics_substeps \
                or physics_substeps < 1:
            raise ValueError(f"physics_substeps must be a whole number >= 1, got "
                             f"{physics_substeps}")
        if model is None:
            from puma_force_control.robots import load_robot
            model = load_robot()
        self.model = model
        self.dof = model.dof
        self.rate_hz = float(rate_hz)
        self.dt = 1.0 / self.rate_hz
        self.steps_per_control = steps_per_control(control_period, self.rate_hz)
        self.control_period = self.steps_per_control * self.dt
        self.physics_substeps = int(physics_substeps)
        self.physics_dt = self.dt / self.physics_substeps
        self.surfaces = tuple(surfaces)
        self.contact = contact
        self._contact_uses_velocity = contact.damping > 0.0 or contact.friction_coefficient > 0.0
        self.torque_limits = np.asarray(
            model.torque_limits if torque_limits is None else torque_limits, float)
        if self.torque_limits.shape != (self.dof,) or not (self.torque_limits > 0.0).all():
            raise ValueError(f"torque_limits must be {self.dof} positive values, got "
                             f"{torque_limits}")
        self.gravity = -float(model.gravity[2])
        # the sensor is read once per control period (step_control, what the nodes use)
        self.sensor = WristSensor(sensor, self.control_period, model.tool_mass, model.tool_com,
                                  self.gravity)
        self._client = p.connect(p.GUI if gui else p.DIRECT)
        self._body = self._load_robot(str(model.urdf))
        self._joints = [self._joint_index(name) for name in model.joint_names]
        self._tip_link = self._link_index(model.tip_link)
        self._tip_offset = np.asarray(model.tip_offset, float)
        self._trace = ContactTrace(self._client, self.surfaces) if gui else None
        self._step = 0
        self.initial_joint_positions = self._initial_pose(initial_joint_positions)
        self.reset()
        self._check_against_kinematics()

    # -- set-up ---------------------------------------------------------------------------------

    def _load_robot(self, urdf) -> int:
        c = self._client
        p.setTimeStep(self.physics_dt, physicsClientId=c)
        p.setGravity(0.0, 0.0, -self.gravity, physicsClientId=c)
        body = p.loadURDF(urdf, useFixedBase=True, flags=p.URDF_USE_INERTIA_FROM_FILE,
                          physicsClientId=c)
        p.changeDynamics(body, -1, linearDamping=0.0, angularDamping=0.0, physicsClientId=c)
        for j in range(p.getNumJoints(body, physicsClientId=c)):
            p.changeDynamics(body, j, linearDamping=0.0, angularDamping=0.0, jointDamping=0.0,
                             maxJointVelocity=PYBULLET_SPEED_CLAMP, physicsClientId=c)
            if p.getJointInfo(body, j, physicsClientId=c)[2] == p.JOINT_REVOLUTE:
                p.changeDynamics(body, j, jointLimitForce=0.0, physicsClientId=c)
                # a velocity motor with zero force: disables PyBullet's default motor
                p.setJointMotorControl2(body, j, p.VELOCITY_CONTROL, force=0.0, physicsClientId=c)
        return body

    def _names(self):
        c = self._client
        for j in range(p.getNumJoints(self._body, physicsClientId=c)):
            info = p.getJointInfo(self._body, j, physicsClientId=c)
            yield j, info[1].decode(), info[12].decode()

    def _joint_index(self, name) -> int:
        for j, joint, _ in self._names():
            if joint == name:
                return j
        raise ValueError(f"the URDF has no joint {name!r}")

    def _link_index(self, name) -> int:
        for j, _, link in self._names():
            if link == name:
                return j  # PyBullet: link index = index of the joint that carries it
        raise ValueError(f"the URDF has no link {name!r}")

    def _check_against_kinematics(self):
        link = p.getLinkState(self._body, self._tip_link, computeForwardKinematics=1,
                              physicsClientId=self._client)
        error = np.abs(np.array(link[4]) - self.state.tip_position).max()
        if error > MODEL_AGREEMENT:
            raise ValueError(f"the URDF's tool tip is {error:.2e} m off the model's kinematics: "
                             "a stale URDF? (the PUMA's: puma_model_info --write-urdf)")

    def _initial_pose(self, q):
        if q is None or not len(q):
            q = self.model.initial_joint_positions
        return _finite_vector("initial_joint_positions", q, self.dof).copy()

    # -- stepping -------------------------------------------------------------------------------

    @property
    def time(self) -> float:
        return self._step * self.dt

    @property
    def physics_client(self) -> int:
        """This world's PyBullet client id (for drawing or inspecting it)."""
        return self._client

    def reset(self, q=None, qd=None, *, next_step=False) -> SimState:
        """Put the arm at q (default: the initial pose), at rest unless qd is given.

        The clock is not set back. With ``next_step`` the reset takes the place of a control
        period (the time advances by control_period), so that a stream of states never repeats a
        time stamp.
        """
        q = self.initial_joint_positions if q is None else _finite_vector("q", q, self.dof)
        qd = np.zeros(self.dof) if qd is None else _finite_vector("qd", qd, self.dof)
        if next_step:
            self._step += self.steps_per_control
        for j, qj, qdj in zip(self._joints, q, qd):
            p.resetJointState(self._body, j, float(qj), float(qdj), physicsClientId=self._client)
        self.sensor.reset()
        self.saturated = np.zeros(self.dof, bool)
        kin = self._tip_kinematics(q, qd)
        self._com_velocity = self._tool_com_velocity(kin)
        if self._trace:
            self._trace.break_line()
        self.state = self._snapshot(q.copy(), qd.copy(), np.zeros(self.dof), kin, np.zeros(3))
        return self.state

    def step(self, tau) -> SimState:
        """Apply tau (dof,) N m, clamped to the torque limits, for one step; return the new state.

        ``saturated`` then tells which joints were clamped.

        Raises ValueError for a malformed tau and PhysicsDivergence if the state blew up (the
        world must then be reset; the failed step did not advance the clock).
        """
        return self._advance(tau, 1)

    def step_control(self, tau) -> SimState:
        """Hold tau (clamped) for one control period, ``steps_per_control`` steps (a zero-order
        hold); the state at its end. ``saturated``: the clamped joints. Raises as ``step``; a
        divergence inside the period leaves the clock at the period's start, so that a
        ``reset(next_step=True)`` in its place stays on the control grid."""
        return self._advance(tau, self.steps_per_control)

    def _advance(self, tau, steps) -> SimState:
        """Hold tau for ``steps`` steps of ``physics_substeps`` substeps each; one snapshot at the
        end (module docstring, Timing)."""
        tau = _finite_vector("tau", tau, self.dof)
        applied = np.minimum(np.maximum(tau, -self.torque_limits), self.torque_limits)
        self.saturated = applied != tau
        c, body, joints, tip = self._client, self._body, self._joints, self._tip_link
        forces = applied.tolist()
        # the substep runs on Python floats and tuples: on 3- and 6-vectors numpy's per-call cost
        # is larger than the arithmetic (about half the substep's time before)
        push = self._push(self.state.tip_position.tolist(), self.state.contact_force.tolist())
        substeps = steps * self.physics_substeps
        for i in range(substeps):
            # a torque command lasts one PyBullet step: it is set again each substep
            p.setJointMotorControlArray(body, joints, p.TORQUE_CONTROL, forces=forces,
                                        physicsClientId=c)
            if push is not None:
                p.applyExternalForce(body, tip, push[1], push[0], p.WORLD_FRAME,
                                     physicsClientId=c)
            p.stepSimulation(physicsClientId=c)
            q, qd = self._read_joints((i + 1) * self.physics_dt)
            if i + 1 < substeps:
                push = self._substep_contact(q, qd)
        q, qd = np.array(q), np.array(qd)
        self._step += steps
        kin = self._tip_kinematics(q, qd)
        com_velocity = self._tool_com_velocity(kin)
        com_acceleration = (com_velocity - self._com_velocity) / (steps * self.dt)
        self._com_velocity = com_velocity
        self.state = self._snapshot(q, qd, applied, kin, com_acceleration)
        if self._trace:
            self._trace.add(self.state)
        return self.state

    @staticmethod
    def _push(position, force):
        """(tip position, -F) as tuples for applyExternalForce; None out of contact."""
        if force[0] == 0.0 and force[1] == 0.0 and force[2] == 0.0:
            return None
        return tuple(position), (-force[0], -force[1], -force[2])

    def _substep_contact(self, q, qd):
        """(tip position, -F) inside a period, None out of contact, on plain floats: the tip's
        position from the model's position-only kinematics; its velocity only where the contact
        needs it (damping or friction), the Jacobian being the dearest part of the substep."""
        position = self.model.tip_position(q)
        surfaces = self.surfaces
        if not any(surface.penetration(position) > 0.0 for surface in surfaces):
            return None  # the common case in free motion
        if self._contact_uses_velocity:
            velocity = (self.model.jacobian(np.array(q))[:3] @ np.array(qd)).tolist()
        else:
            velocity = _ZERO3
        return self._push(position, contact_force_tuple(surfaces, self.contact, position,
                                                        velocity))

    def _read_joints(self, elapsed):
        """q, qd (lists) after ``elapsed`` seconds of the current advance; PhysicsDivergence if
        blown up."""
        states = p.getJointStates(self._body, self._joints, physicsClientId=self._client)
        q = [s[0] for s in states]
        qd = [s[1] for s in states]
        # on the Python floats (numpy's reductions cost more than the PyBullet step's share
        # here): a sum is finite only if every term is; a NaN speed fails the comparison
        speed = max(map(abs, qd))
        if not (math.isfinite(sum(q) + sum(qd)) and speed <= DIVERGENCE_SPEED):
            if not (all(map(math.isfinite, q)) and all(map(math.isfinite, qd))):
                raise PhysicsDivergence(f"non-finite joint state at t = {self.time + elapsed:.3f}"
                                        f" s: q = {q}, qd = {qd}")
            if speed > DIVERGENCE_SPEED:
                raise PhysicsDivergence(
                    f"runaway joint speed at t = {self.time + elapsed:.3f} s: qd = "
                    f"{[round(v, 1) for v in qd]} rad/s (limit {DIVERGENCE_SPEED})")
        return q, qd

    def _tip_kinematics(self, q, qd) -> _Kinematics:
        """From PyBullet's joint state (double precision) through the model's kinematics (the
        thesis' eqs. 4.7-4.15 for the PUMA): the same chain as the URDF, without the single
        precision of PyBullet's link states."""
        position, rotation = self.model.fk(q)
        twist = self.model.jacobian(q) @ qd
        return _Kinematics(position, rotation, twist[:3], twist[3:])

    def _tool_com_velocity(self, kin: _Kinematics):
        """Velocity of the tool's centre of mass (rigid with the tip)."""
        com_from_tip = kin.rotation @ (self.sensor.tool_com - self._tip_offset)
        return kin.velocity + _cross(kin.angular_velocity, com_from_tip)

    def _snapshot(self, q, qd, tau, kin, com_acceleration) -> SimState:
        force = contact_force(self.surfaces, self.contact, kin.position.tolist(),
                              kin.velocity.tolist())
        ft_force, ft_torque = self.sensor.measure(kin.rotation, self._tip_offset, com_acceleration,
                                                  force, time=self.time)
        return SimState(step=self._step, time=self.time, q=q, qd=qd, tau=tau,
                        tip_position=kin.position, tip_velocity=kin.velocity,
                        tip_rotation=kin.rotation, contact_force=force,
                        ft_force=ft_force, ft_torque=ft_torque)

    def close(self):
        if self._client is not None and p.isConnected(self._client):
            p.disconnect(self._client)
        self._client = None

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


class ContactTrace:
    """GUI only: the surfaces as translucent boxes, and a trace of the tip on them whose line
    width grows with the contact force."""

    PERIOD = 0.01          # s of sim time between trace segments
    WIDTH_PER_NEWTON = 0.2  # px/N: 15 N draws a 4 px line
    MAX_WIDTH = 12.0
    LIFT = 0.001           # m: drawn this far in front of the face, so that it stays visible

    def __init__(self, client, surfaces):
        self._client = client
        self._surfaces = surfaces
        self._last_point = None
        self._last_time = -math.inf
        for surface in surfaces:
            self._draw_box(surface)

    def _draw_box(self, surface):
        point, normal, u, v = surface.arrays()
        half = np.array([surface.thickness, surface.extent_u[1] - surface.extent_u[0],
                         surface.extent_v[1] - surface.extent_v[0]]) / 2.0
        centre = (point - normal * half[0] + u * (surface.extent_u[0] + half[1])
                  + v * (surface.extent_v[0] + half[2]))
        # box axes: x along -normal (into the material), y along u, z along v
        rotation = np.column_stack((-normal, u, _cross(-normal, u)))
        shape = p.createVisualShape(p.GEOM_BOX, halfExtents=half.tolist(),
                                    rgbaColor=[0.6, 0.7, 0.8, 0.5], physicsClientId=self._client)
        p.createMultiBody(baseMass=0.0, baseVisualShapeIndex=shape, basePosition=centre.tolist(),
                          baseOrientation=matrix_to_quaternion(rotation).tolist(),
                          physicsClientId=self._client)

    def width(self, force_magnitude) -> float:
        return min(self.MAX_WIDTH, 1.0 + self.WIDTH_PER_NEWTON * force_magnitude)

    def break_line(self):
        self._last_point = None

    def add(self, state: SimState):
        if state.time - self._last_time < self.PERIOD:
            return
        self._last_time = state.time
        point = self.surface_point(state.tip_position)
        if point is None or not state.in_contact:
            self._last_point = None
            return
        if self._last_point is not None:
            p.addUserDebugLine(self._last_point.tolist(), point.tolist(), [0.9, 0.1, 0.1],
                               lineWidth=self.width(float(np.linalg.norm(state.contact_force))),
                               physicsClientId=self._client)
        self._last_point = point

    def surface_point(self, position):
        """The tip projected onto the face it penetrates most, lifted in front of it."""
        depths = [(s.penetration(position), s) for s in self._surfaces]
        depth, surface = max(depths, key=lambda d: d[0], default=(0.0, None))
        if depth <= 0.0:
            return None
        return position + (depth + self.LIFT) * np.asarray(surface.normal, float)


def steps_per_control(control_period, rate_hz) -> int:
    """Physics steps per control period; ValueError unless it is a whole number (>= 1).
    ``control_period`` None or 0 means one step (the controller runs at the physics rate)."""
    if not control_period:
        return 1
    ratio = float(control_period) * float(rate_hz)
    steps = round(ratio) if math.isfinite(ratio) else 0
    if steps < 1 or abs(ratio - steps) > 1e-6 * ratio:
        raise ValueError(f"control_period {control_period:g} s must be a whole number of physics "
                         f"steps (1/rate_hz = {1.0 / rate_hz:g} s), e.g. {3.0 / rate_hz:g}")
    return steps


def _cross(a, b) -> np.ndarray:
    """a x b of 3-vectors (np.cross costs ~10 us a call: too much for the 1 kHz loop)."""
    return np.array([a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2],
                     a[0] * b[1] - a[1] * b[0]])


def _finite_vector(name, value, size) -> np.ndarray:
    arr = np.asarray(value, dtype=float)
    if arr.shape != (size,):
        raise ValueError(f"{name} must have {size} values, got shape {arr.shape}")
    # each value (not their sum, which overflows for finite ones such as 1e308 + 1e308); on the
    # Python floats, the cheapest check for six values
    if not all(map(math.isfinite, arr.tolist())):
        raise ValueError(f"{name} must be finite, got {arr.tolist()}")
    return arr
