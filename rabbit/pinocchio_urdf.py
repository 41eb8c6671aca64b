"""A walker URDF in Pinocchio with a planar root (x, z, rotation about y), and its D and G
in rabbit's coordinates: an independent check of the URDF import (tests/toolchain/test_urdf.py).

Pinocchio (`pin`, optional) reads the file itself (`pin.buildModelFromUrdf(path, root)`),
the root a composite of two prismatic joints (x, z) and a revolute about y: the planar base
a torso-rooted walker URDF leaves to the user. Its configuration is (x, z, theta, joint
angles), theta the torso's pitch. For rabbit's absolute angles q (clockwise from the backward
horizontal, looking along -y at the x-z plane; README conventions), with joints turning about
+y (positive = the child pitches toward +x at the top of its frame):

    theta = q3 - pi/2,  hip_st = q2 - q3,  knee_st = q1 - q2,
    hip_sw = q4 - q3,  knee_sw = q5 - q4,

and (x, z) put the stance foot at the origin. With J = d(q_pin)/dq (the rows of the angles
are constant; those of x, z follow from the stance foot's Jacobian J_f: J_f v = 0), kinetic
and potential energy give D = J^T M J and G = J^T g(q_pin).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np


def build(path: str | Path):
    """(pin.Model, pin.Data) of a walker URDF with the planar root (x, z, pitch about y)."""
    import pinocchio as pin

    root = pin.JointModelComposite()
    root.addJoint(pin.JointModelPX())
    root.addJoint(pin.JointModelPZ())
    root.addJoint(pin.JointModelRY())
    model = pin.buildModelFromUrdf(str(path), root)
    return model, model.createData()


class PinocchioWalker:
    """D(q) and G(q) of a walker URDF through Pinocchio, in rabbit's absolute angles.

    stance, swing: the (hip, knee) joint names of the legs taken as stance and swing; foot:
    the frame at the stance foot (a fixed child link of the stance shin), or (knee joint,
    xyz) for a shin without one: a frame is added at xyz in the knee joint's frame."""

    def __init__(
        self,
        path,
        stance: tuple[str, str],
        swing: tuple[str, str],
        foot: str | tuple[str, tuple[float, float, float]],
    ):
        import pinocchio as pin

        self.pin = pin
        self.model, self.data = build(path)
        if self.model.nv != 7:
            raise ValueError(f"expected nv = 7 (base 3, joints 4), got {self.model.nv}")
        if not isinstance(foot, str):
            joint, xyz = foot
            frame = pin.Frame(
                "rabbit_stance_foot",
                self.model.getJointId(joint),
                pin.SE3(np.eye(3), np.array(xyz, dtype=float)),
                pin.FrameType.OP_FRAME,
            )
            self.model.addFrame(frame)
            self.data = self.model.createData()
            foot = "rabbit_stance_foot"
        self.foot = self.model.getFrameId(foot)
        # rows of the angles in q_pin (idx_v of each joint): d(q_pin)/dq for (theta, joints)
        A = np.zeros((7, 5))
        A[2, 2] = 1.0
        for name, plus, minus in (
            (stance[0], 1, 2),
            (stance[1], 0, 1),
            (swing[0], 3, 2),
            (swing[1], 4, 3),
        ):
            i = self.model.joints[self.model.getJointId(name)].idx_v
            A[i, plus], A[i, minus] = 1.0, -1.0
        self.A = A
        self.offset = np.zeros(7)
        self.offset[2] = -np.pi / 2

    def configuration(self, q) -> np.ndarray:
        """q_pin of rabbit's q: angles by the map, then x, z that put the stance foot at 0
        (pin.integrate from the neutral pose: a continuous joint's q is (cos, sin))."""
        pin = self.pin
        v = self.A @ np.asarray(q, dtype=float) + self.offset
        v[:2] = 0.0
        qp = pin.integrate(self.model, pin.neutral(self.model), v)
        pin.framesForwardKinematics(self.model, self.data, qp)
        foot = self.data.oMf[self.foot].translation
        v[0], v[1] = -foot[0], -foot[2]
        return pin.integrate(self.model, pin.neutral(self.model), v)

    def jacobian(self, qp) -> np.ndarray:
        """d(q_pin)/dq (7 x 5) at q_pin."""
        pin = self.pin
        Jf = pin.computeFrameJacobian(
            self.model, self.data, qp, self.foot, pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
        )[[0, 2], :]
        J = self.A.copy()
        J[:2, :] = -np.linalg.solve(Jf[:, :2], Jf[:, 2:] @ self.A[2:, :])
        return J

    def mass_matrix(self, q) -> np.ndarray:
        qp = self.configuration(q)
        M = self.pin.crba(self.model, self.data, qp)
        M = np.triu(M) + np.triu(M, 1).T
        J = self.jacobian(qp)
        return J.T @ M @ J

    def gravity_vector(self, q) -> np.ndarray:
        qp = self.configuration(q)
        g = self.pin.computeGeneralizedGravity(self.model, self.data, qp)
        return self.jacobian(qp).T @ g
