//! Denavit-Hartenberg chains, forward kinematics and the geometric Jacobian.

use crate::error::KinematicsError;
use crate::limits::JointLimits;
use crate::{Joints, Twist};
use nalgebra::{Isometry3, Matrix6, Translation3, UnitQuaternion, Vector3};

/// Number of joints.
pub const DOF: usize = 6;

/// One revolute joint in standard DH convention: Rz(q + offset) · Tz(d) · Tx(a) · Rx(alpha).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct DhLink {
    /// Link length along x, metres.
    pub a: f64,
    /// Link twist about x, radians.
    pub alpha: f64,
    /// Link offset along z, metres.
    pub d: f64,
    /// Joint angle at q = 0, radians.
    pub offset: f64,
}

impl DhLink {
    /// The transform from this joint's frame to the next at joint angle `q`.
    pub fn transform(&self, q: f64) -> Isometry3<f64> {
        let theta = q + self.offset;
        let (st, ct) = theta.sin_cos();
        let rotation = UnitQuaternion::from_axis_angle(&Vector3::z_axis(), theta)
            * UnitQuaternion::from_axis_angle(&Vector3::x_axis(), self.alpha);
        Isometry3::from_parts(Translation3::new(self.a * ct, self.a * st, self.d), rotation)
    }
}

/// A 6-joint arm: DH links, joint limits, the base in the world and the tool on the flange.
#[derive(Clone, Debug, PartialEq)]
pub struct Chain {
    links: [DhLink; DOF],
    limits: [JointLimits; DOF],
    base: Isometry3<f64>,
    tool: Isometry3<f64>,
}

impl Chain {
    /// Checks every parameter and limit.
    pub fn new(
        links: [DhLink; DOF],
        limits: [JointLimits; DOF],
        base: Isometry3<f64>,
        tool: Isometry3<f64>,
    ) -> Result<Self, KinematicsError> {
        for (j, l) in links.iter().enumerate() {
            for (name, value) in [("a", l.a), ("alpha", l.alpha), ("d", l.d), ("offset", l.offset)] {
                if !value.is_finite() {
                    return Err(KinematicsError::NotFinite { joint: j + 1, name, value });
                }
            }
        }
        for (j, l) in limits.iter().enumerate() {
            l.validate(j + 1)?;
        }
        Ok(Self { links, limits, base, tool })
    }

    /// The DH links.
    pub fn links(&self) -> &[DhLink; DOF] {
        &self.links
    }

    /// The joint limits.
    pub fn limits(&self) -> &[JointLimits; DOF] {
        &self.limits
    }

    /// The tool (e.g. camera) pose on the flange.
    pub fn tool(&self) -> &Isometry3<f64> {
        &self.tool
    }

    /// The same chain with another tool on the flange (e.g. the hand-eye transform).
    pub fn with_tool(&self, tool: Isometry3<f64>) -> Self {
        Self { tool, ..self.clone() }
    }

    /// The flange in the world (no tool).
    pub fn flange(&self, q: &Joints) -> Isometry3<f64> {
        self.links.iter().zip(q.iter()).fold(self.base, |t, (l, &qi)| t * l.transform(qi))
    }

    /// The tool in the world.
    pub fn forward(&self, q: &Joints) -> Isometry3<f64> {
        self.flange(q) * self.tool
    }

    /// Geometric Jacobian of the tool point in the world frame: rows (v; ω), columns joints.
    pub fn jacobian(&self, q: &Joints) -> Matrix6<f64> {
        let mut frames = [self.base; DOF];
        let mut t = self.base;
        for (i, (l, &qi)) in self.links.iter().zip(q.iter()).enumerate() {
            frames[i] = t;
            t *= l.transform(qi);
        }
        let p = (t * self.tool).translation.vector;
        let mut j = Matrix6::zeros();
        for (i, f) in frames.iter().enumerate() {
            // Joint i turns about the z axis of the frame before it.
            let z: Vector3<f64> = f.rotation * Vector3::z();
            let v = z.cross(&(p - f.translation.vector));
            j.fixed_view_mut::<3, 1>(0, i).copy_from(&v);
            j.fixed_view_mut::<3, 1>(3, i).copy_from(&z);
        }
        j
    }

    /// Geometric Jacobian expressed in the tool frame (the frame a camera twist is given in).
    pub fn jacobian_tool(&self, q: &Joints) -> Matrix6<f64> {
        let r = self.forward(q).rotation.to_rotation_matrix().into_inner().transpose();
        let mut rot = Matrix6::zeros();
        rot.fixed_view_mut::<3, 3>(0, 0).copy_from(&r);
        rot.fixed_view_mut::<3, 3>(3, 3).copy_from(&r);
        rot * self.jacobian(q)
    }

    /// The twist of the tool, in the tool frame, for joint velocities `qd`.
    pub fn tool_twist(&self, q: &Joints, qd: &Joints) -> Twist {
        self.jacobian_tool(q) * qd
    }
}
