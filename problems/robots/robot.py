"""The Robot: a Pinocchio model with one end-effector point and its kinematics/dynamics."""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
import pinocchio as pin

from problems.errors import ConfigError

_LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED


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
        self._lower = np.tril_indices(model.nv, -1)
        self._zero = np.zeros(model.nv)
        self._shape = (model.nv,)

    @property
    def n(self) -> int:
        """Number of joints (degrees of freedom)."""
        return self.model.nv

    def __repr__(self) -> str:
        return f"Robot({self.name!r}, n={self.n}, frame={self.frame!r})"

    def _q(self, q: np.ndarray) -> np.ndarray:
        if q.__class__ is np.ndarray and q.dtype is _FLOAT and q.shape == self._shape:
            return q  # the common case, checked in a few attribute lookups
        q = np.asarray(q, dtype=float)
        if q.shape != self._shape:
            raise ValueError(
                f"{self.name}: expected a joint vector of shape ({self.n},), got {q.shape}"
            )
        return q

    # -- kinematics -------------------------------------------------------------------

    def position(self, q: np.ndarray) -> np.ndarray:
        """End-effector position F(q) in the world frame, (3,) [m]."""
        pin.forwardKinematics(self.model, self.data, self._q(q))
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
        """Position Jacobian J(q) = dF/dq, (3, n) [m/rad]."""
        jac = pin.computeFrameJacobian(self.model, self.data, self._q(q), self.frame_id, _LWA)
        return jac[:3].copy()

    def jacobian_rate(self, q: np.ndarray, dq: np.ndarray) -> np.ndarray:
        """Time derivative of J along the motion (q, dq), (3, n) [m/(rad s)]."""
        return self.point_kinematics(q, dq).jacobian_rate

    def point_kinematics(self, q: np.ndarray, dq: np.ndarray) -> PointKinematics:
        """F, J and dJ/dt in one Pinocchio pass (copies: safe to keep)."""
        position, jac6, jac6_rate = self._point_kinematics(self._q(q), self._q(dq))
        return PointKinematics(position.copy(), jac6[:3].copy(), jac6_rate[:3].copy())

    def _point_kinematics(
        self, q: np.ndarray, dq: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """What a scheme needs per step, for q and dq already checked by :meth:`_q`: F
        (3,), the frame Jacobian (6, n) and its time derivative (6, n), rows 0-2 linear,
        world-aligned. Pinocchio's own arrays: the next call on this robot overwrites them."""
        model, data, frame = self.model, self.data, self.frame_id
        pin.computeJointJacobiansTimeVariation(model, data, q, dq)
        return (
            pin.updateFramePlacement(model, data, frame).translation,
            pin.getFrameJacobian(model, data, frame, _LWA),
            pin.getFrameJacobianTimeVariation(model, data, frame, _LWA),
        )

    # -- dynamics ---------------------------------------------------------------------

    def mass(self, q: np.ndarray) -> np.ndarray:
        """Joint-space inertia matrix M(q), symmetric (n, n) [kg m^2]."""
        mass = pin.crba(self.model, self.data, self._q(q)).copy()
        # crba fills only the upper triangle: mirror it.
        mass[self._lower] = mass.T[self._lower]
        return mass

    def mass_rate(self, q: np.ndarray, dq: np.ndarray) -> np.ndarray:
        """dM/dt along (q, dq) = C + C' with C Pinocchio's Coriolis matrix, (n, n)."""
        coriolis = pin.computeCoriolisMatrix(self.model, self.data, self._q(q), self._q(dq))
        return coriolis + coriolis.T

    def nonlinear(self, q: np.ndarray, dq: np.ndarray) -> np.ndarray:
        """h(q, dq) = C(q, dq) dq + g(q): Coriolis, centrifugal and gravity, (n,) [N m]."""
        return pin.nonLinearEffects(self.model, self.data, self._q(q), self._q(dq)).copy()

    def nonlinear_rate(self, q: np.ndarray, dq: np.ndarray, ddq: np.ndarray) -> np.ndarray:
        """dh/dt = dh/dq dq + dh/ddq ddq along (q, dq, ddq), (n,) [N m/s].

        From ``computeRNEADerivatives`` at zero acceleration, where RNEA returns h.
        """
        zero = np.zeros(self.n)
        dtau_dq, dtau_dv, _ = pin.computeRNEADerivatives(
            self.model, self.data, self._q(q), self._q(dq), zero
        )
        return dtau_dq @ dq + dtau_dv @ self._q(ddq)

    def gravity(self, q: np.ndarray) -> np.ndarray:
        """Generalized gravity g(q), (n,) [N m]."""
        return pin.computeGeneralizedGravity(self.model, self.data, self._q(q)).copy()
