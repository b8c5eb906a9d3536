"""The Robot: a Pinocchio model with one end-effector point and its kinematics/dynamics."""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
import pinocchio as pin

from problems.errors import ConfigError
from problems.limits import JointLimits

_LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
# Pinocchio's functions a scheme calls at every step, looked up once.
_JACOBIANS_RATE = pin.computeJointJacobiansTimeVariation
_FRAME_PLACEMENT = pin.updateFramePlacement
_FRAME_JACOBIAN = pin.getFrameJacobian
_FRAME_JACOBIAN_RATE = pin.getFrameJacobianTimeVariation
_RNEA_DERIVATIVES = pin.computeRNEADerivatives
_CORIOLIS = pin.computeCoriolisMatrix
_FORWARD_KINEMATICS = pin.forwardKinematics
_CLASSICAL_ACCELERATION = pin.getFrameClassicalAcceleration


class PointKinematics(NamedTuple):
    """End-effector position terms at one state, from one Pinocchio pass.

    Attributes
    ----------
    position
        F(q), end-effector point in the world frame, shape (3,) [m].
    jacobian
        J(q) = dF/dq, shape (3, n) [m/rad].
    jacobian_rate
        dJ/dt at (q, dq), shape (3, n) [m/(rad s)].
    """

    position: np.ndarray
    jacobian: np.ndarray
    jacobian_rate: np.ndarray


_FLOAT = np.dtype(float)


class Robot:
    """A serial arm whose task is the position of one end-effector frame.

    All quantities come from Pinocchio. Angles in [rad], lengths in [m], time in [s],
    torques in [N m]. The world frame is the frame gravity is expressed in (z up).

    Parameters
    ----------
    name
        Registry name, e.g. ``"jaco2"``.
    model
        A ``pinocchio.Model`` with revolute or prismatic joints only (nq == nv).
    frame
        Name of the end-effector frame in ``model``.
    q0
        Start configuration theta0 (n,) [rad]: the paper's for the JACO2, a
        well-conditioned pose otherwise.
    description
        One line for listings.
    limits
        The joint limits (:class:`problems.limits.JointLimits`, n joints); default: those
        the Pinocchio model carries (:meth:`JointLimits.from_model`, from a URDF's
        ``<limit>`` tags; unbounded for a model built by hand).

    Notes
    -----
    A Robot owns one ``pinocchio.Data`` and is therefore not thread safe; give each
    thread or process its own Robot (they are cheap to load).
    """

    def __init__(
        self,
        name: str,
        model: pin.Model,
        frame: str,
        q0: np.ndarray,
        description: str = "",
        limits: JointLimits | None = None,
    ) -> None:
        if model.nq != model.nv:
            raise ConfigError(
                f"robot {name!r}: nq={model.nq} != nv={model.nv}; only revolute and "
                "prismatic joints are supported (no continuous or free joints)"
            )
        if not model.existFrame(frame):
            valid = ", ".join(f.name for f in model.frames)
            raise ConfigError(f"robot {name!r} has no frame {frame!r}; frames: {valid}")
        q0 = np.asarray(q0, dtype=float).reshape(-1)
        if q0.shape != (model.nq,):
            raise ConfigError(f"robot {name!r}: q0 has {q0.size} entries, expected {model.nq}")
        self.name = name
        self.model = model
        self.data = model.createData()
        self.frame = frame
        self.frame_id = model.getFrameId(frame)
        self.q0 = q0
        self.q0.setflags(write=False)
        self.description = description
        if limits is None:
            limits = JointLimits.from_model(model, label=f"{name} model")
        elif not isinstance(limits, JointLimits) or limits.n != model.nv:
            got = limits.n if isinstance(limits, JointLimits) else type(limits).__name__
            raise ConfigError(
                f"robot {name!r}: limits must be JointLimits of {model.nv} joints, got {got}"
            )
        self._limits = limits
        self._lower = np.tril_indices(model.nv, -1)
        self._zero = np.zeros(model.nv)
        self._shape = (model.nv,)

    @property
    def n(self) -> int:
        """Number of joints (degrees of freedom)."""
        return self.model.nv

    @property
    def limits(self) -> JointLimits:
        """The joint limits: angles [rad] in this model's convention, velocities [rad/s],
        accelerations [rad/s^2], torques [N m] (docs/model.md section 11). Schemes pose
        them as bounds only when given ``limits=`` (off by default)."""
        return self._limits

    def __repr__(self) -> str:
        return f"Robot({self.name!r}, n={self.n}, frame={self.frame!r})"

    def joint_vector(self, q: np.ndarray) -> np.ndarray:
        """q as a float array of shape (n,) (itself when it is one already: checked in a
        few attribute lookups, cheap enough for every step), else ValueError."""
        if q.__class__ is np.ndarray and q.dtype is _FLOAT and q.shape == self._shape:
            return q
        q = np.asarray(q, dtype=float)
        if q.shape != self._shape:
            raise ValueError(
                f"{self.name}: expected a joint vector of shape ({self.n},), got {q.shape}"
            )
        return q

    # -- what a scheme calls at every step ---------------------------------------------
    # Pinocchio's own arrays, not copies (a copy costs as much as the arithmetic on it):
    # the next call on this robot overwrites them. q, dq, ddq: from joint_vector.

    def kinematics_terms(
        self, q: np.ndarray, dq: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(F, J6, dJ6) at (q [rad], dq [rad/s]) in one Pinocchio pass: the end-effector
        point F (3,) [m], the frame Jacobian J6 (6, n) and its time derivative dJ6
        (6, n), world-aligned, rows 0-2 linear (the position's J = dF/dq [m/rad] and
        dJ/dt [m/(rad s)])."""
        model, data, frame = self.model, self.data, self.frame_id
        _JACOBIANS_RATE(model, data, q, dq)
        return (
            _FRAME_PLACEMENT(model, data, frame).translation,
            _FRAME_JACOBIAN(model, data, frame, _LWA),
            _FRAME_JACOBIAN_RATE(model, data, frame, _LWA),
        )

    def dynamics_terms(
        self, q: np.ndarray, dq: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """(M, h, dh/dq, dh/ddq, C) at (q [rad], dq [rad/s]) in one RNEA-derivatives pass
        and one Coriolis pass: the joint-space inertia M(q) (n, n) [kg m^2] with only
        its upper triangle filled, h(q, dq) = C dq + g (n,) [N m] (RNEA at zero
        acceleration), its partial derivatives (n, n) [N m/rad, N m s/rad], and
        Pinocchio's Coriolis matrix C(q, dq) (n, n), for which dM/dt = C + C'."""
        model, data = self.model, self.data
        bias_dq, bias_ddq, mass_upper = _RNEA_DERIVATIVES(model, data, q, dq, self._zero)
        bias = data.tau
        return mass_upper, bias, bias_dq, bias_ddq, _CORIOLIS(model, data, q, dq)

    def drift(self, q: np.ndarray, dq: np.ndarray) -> np.ndarray:
        """dJ dq at (q [rad], dq [rad/s]): the end-effector acceleration at zero joint
        acceleration, (3,) [m/s^2]."""
        model, data, frame = self.model, self.data, self.frame_id
        _FORWARD_KINEMATICS(model, data, q, dq, self._zero)
        return _CLASSICAL_ACCELERATION(model, data, frame, _LWA).linear

    # -- kinematics -------------------------------------------------------------------

    def position(self, q: np.ndarray) -> np.ndarray:
        """End-effector position F(q) in the world frame, (3,) [m]."""
        pin.forwardKinematics(self.model, self.data, self.joint_vector(q))
        return pin.updateFramePlacement(self.model, self.data, self.frame_id).translation.copy()

    def positions(self, qs: np.ndarray) -> np.ndarray:
        """F(q) for each row of qs (K, n): (K, 3) [m]."""
        qs = np.asarray(qs, dtype=float).reshape(-1, self.n)
        model, data, frame = self.model, self.data, self.frame_id
        out = np.empty((len(qs), 3))
        for k, q in enumerate(qs):
            pin.forwardKinematics(model, data, q)
            out[k] = pin.updateFramePlacement(model, data, frame).translation
        return out

    def jacobian(self, q: np.ndarray) -> np.ndarray:
        """Position Jacobian J(q) = dF/dq, (3, n) [m/rad] (Pinocchio's own Jacobian pass,
        independent of :meth:`kinematics_terms`)."""
        jac = pin.computeFrameJacobian(
            self.model, self.data, self.joint_vector(q), self.frame_id, _LWA
        )
        return jac[:3].copy()

    def jacobian_rate(self, q: np.ndarray, dq: np.ndarray) -> np.ndarray:
        """Time derivative of J along the motion (q, dq), (3, n) [m/(rad s)]."""
        return self.point_kinematics(q, dq).jacobian_rate

    def point_kinematics(self, q: np.ndarray, dq: np.ndarray) -> PointKinematics:
        """F, J and dJ/dt of :meth:`kinematics_terms`, as copies (safe to keep)."""
        position, jac6, jac6_rate = self.kinematics_terms(
            self.joint_vector(q), self.joint_vector(dq)
        )
        return PointKinematics(position.copy(), jac6[:3].copy(), jac6_rate[:3].copy())

    # -- dynamics: :meth:`dynamics_terms` for one state, as copies ---------------------

    def mass(self, q: np.ndarray) -> np.ndarray:
        """Joint-space inertia matrix M(q), symmetric (n, n) [kg m^2]."""
        mass = self.dynamics_terms(self.joint_vector(q), self._zero)[0].copy()
        # Only the upper triangle is filled: mirror it.
        mass[self._lower] = mass.T[self._lower]
        return mass

    def mass_rate(self, q: np.ndarray, dq: np.ndarray) -> np.ndarray:
        """dM/dt along (q, dq) = C + C' with C Pinocchio's Coriolis matrix, (n, n)."""
        coriolis = self.dynamics_terms(self.joint_vector(q), self.joint_vector(dq))[4]
        return coriolis + coriolis.T

    def nonlinear(self, q: np.ndarray, dq: np.ndarray) -> np.ndarray:
        """h(q, dq) = C(q, dq) dq + g(q): Coriolis, centrifugal and gravity, (n,) [N m]."""
        return self.dynamics_terms(self.joint_vector(q), self.joint_vector(dq))[1].copy()

    def nonlinear_rate(self, q: np.ndarray, dq: np.ndarray, ddq: np.ndarray) -> np.ndarray:
        """dh/dt = dh/dq dq + dh/ddq ddq along (q, dq, ddq), (n,) [N m/s]."""
        dq = self.joint_vector(dq)
        _, _, bias_dq, bias_ddq, _ = self.dynamics_terms(self.joint_vector(q), dq)
        return bias_dq @ dq + bias_ddq @ self.joint_vector(ddq)

    def gravity(self, q: np.ndarray) -> np.ndarray:
        """Generalized gravity g(q), (n,) [N m] (Pinocchio's own gravity pass)."""
        return pin.computeGeneralizedGravity(self.model, self.data, self.joint_vector(q)).copy()
