//! Analytic Jacobians (eq. 11–12) of points attached to segments, with respect to all 30 parameters.
//!
//! For a point `p` on a segment: the translation columns are the identity; rotation column `k` is
//! `a_k × (p − t)` with `a_k` the k-th column of the rotation vector's left Jacobian and `t` the wrist
//! position; the column of a revolute joint `j` above the segment is `ω_j × (p − o_j)` (world axis `ω_j`,
//! joint origin `o_j`); every other column is exactly zero. A [`PointJacobian`] stores only the non-zero
//! columns; [`PointJacobian::to_dense`] expands them.

use glam::DVec3;

use crate::chain::{MAX_CHAIN, SEGMENT_COUNT};
use crate::{DOF_COUNT, Dof, HandFrames, Segment};

/// A point fixed in a segment's frame (eq. 13: held fixed there during an iteration).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AttachedPoint {
    /// The segment carrying the point.
    pub segment: Segment,
    /// Its coordinates in the segment's frame (mm).
    pub local: DVec3,
}

/// The 3×30 Jacobian of one attached point, stored by its non-zero columns.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PointJacobian {
    /// The segment the point is attached to; its chain gives the meaning of `chain`.
    pub segment: Segment,
    /// Columns of the three rotation parameters (`Dof::WristRx..=WristRz`).
    pub rotation: [DVec3; 3],
    /// Columns of the revolute joints above the segment, in the order of [`Segment::chain_dofs`]; unused
    /// entries are zero.
    pub chain: [DVec3; MAX_CHAIN],
}

impl PointJacobian {
    /// The column of one parameter (zero for joints not above the point).
    pub fn column(&self, dof: Dof) -> DVec3 {
        let i = dof.index();
        if i < 3 {
            let mut e = DVec3::ZERO;
            e[i] = 1.0;
            return e;
        }
        if i < 6 {
            return self.rotation[i - 3];
        }
        let dofs = self.segment.chain_dofs();
        match dofs.iter().position(|d| *d == dof) {
            Some(k) => self.chain[k],
            None => DVec3::ZERO,
        }
    }

    /// The full matrix as three rows of 30.
    pub fn to_dense(&self) -> [[f64; DOF_COUNT]; 3] {
        let mut rows = [[0.0; DOF_COUNT]; 3];
        for (i, row) in rows.iter_mut().enumerate() {
            row[i] = 1.0;
            for k in 0..3 {
                row[3 + k] = self.rotation[k][i];
            }
        }
        for (k, dof) in self.segment.chain_dofs().iter().enumerate() {
            for (i, row) in rows.iter_mut().enumerate() {
                row[dof.index()] = self.chain[k][i];
            }
        }
        rows
    }

    /// `gradient += Jᵀ v`: the contribution of a residual-weighted vector (for a squared residual `r`,
    /// pass `v = 2 r`).
    #[inline]
    pub fn accumulate_transpose(&self, v: DVec3, gradient: &mut [f64; DOF_COUNT]) {
        gradient[0] += v.x;
        gradient[1] += v.y;
        gradient[2] += v.z;
        for k in 0..3 {
            gradient[3 + k] += self.rotation[k].dot(v);
        }
        for (k, dof) in self.segment.chain_dofs().iter().enumerate() {
            gradient[dof.index()] += self.chain[k].dot(v);
        }
    }
}

impl HandFrames {
    /// The Jacobian of the camera-frame point `p` moving rigidly with `segment`.
    #[inline]
    pub fn jacobian_at(&self, segment: Segment, p: DVec3) -> PointJacobian {
        let arm = p - self.camera_from_wrist.translation;
        let rotation =
            [self.rotation_axes[0].cross(arm), self.rotation_axes[1].cross(arm), self.rotation_axes[2].cross(arm)];
        let mut chain = [DVec3::ZERO; MAX_CHAIN];
        for (k, dof) in segment.chain_dofs().iter().enumerate() {
            let j = dof.index() - 6;
            chain[k] = self.joint_axes[j].cross(p - self.camera_from_joint[j].translation);
        }
        PointJacobian { segment, rotation, chain }
    }

    /// The camera-frame position and Jacobian of an attached point.
    #[inline]
    pub fn attached_jacobian(&self, point: &AttachedPoint) -> (DVec3, PointJacobian) {
        let p = self.point(point.segment, point.local);
        (p, self.jacobian_at(point.segment, p))
    }

    /// Positions and Jacobians of a batch of attached points, written into caller-owned buffers
    /// (cleared first; no allocation once they have grown to the batch size).
    pub fn jacobians_into(&self, points: &[AttachedPoint], positions: &mut Vec<DVec3>, out: &mut Vec<PointJacobian>) {
        positions.clear();
        out.clear();
        positions.extend(points.iter().map(|a| self.point(a.segment, a.local)));
        out.extend(points.iter().zip(positions.iter()).map(|(a, p)| self.jacobian_at(a.segment, *p)));
    }
}

/// The sums `Σ Jᵀ v` of many points, gathered per segment as the sum of the vectors and of their
/// moments: a revolute column contributes `(ω × (p − o))·v = ω·(p × v − o × v)`, so the points of one
/// segment need only `Σ v` and `Σ p × v`, and the chain is walked once per segment in
/// [`HandFrames::accumulate_wrenches`] instead of once per point (the same sum up to rounding).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SegmentWrenches {
    force: [DVec3; SEGMENT_COUNT],
    moment: [DVec3; SEGMENT_COUNT],
}

impl Default for SegmentWrenches {
    fn default() -> Self {
        SegmentWrenches { force: [DVec3::ZERO; SEGMENT_COUNT], moment: [DVec3::ZERO; SEGMENT_COUNT] }
    }
}

impl SegmentWrenches {
    /// Adds the vector `v` (for a squared residual `r`, `v = 2 r`) at the camera-frame point `p` moving
    /// rigidly with `segment`.
    #[inline]
    pub fn add(&mut self, segment: Segment, p: DVec3, v: DVec3) {
        let s = segment.index();
        self.force[s] += v;
        self.moment[s] += p.cross(v);
    }
}

impl HandFrames {
    /// `gradient += Σ J(p)ᵀ v` over every point added to `wrenches` (each with the Jacobian of its
    /// segment at this state).
    pub fn accumulate_wrenches(&self, wrenches: &SegmentWrenches, gradient: &mut [f64; DOF_COUNT]) {
        let (mut force, mut moment) = (DVec3::ZERO, DVec3::ZERO);
        for segment in Segment::ALL {
            let (f, m) = (wrenches.force[segment.index()], wrenches.moment[segment.index()]);
            force += f;
            moment += m;
            for dof in segment.chain_dofs() {
                let j = dof.index() - 6;
                let o = self.camera_from_joint[j].translation;
                gradient[dof.index()] += self.joint_axes[j].dot(m - o.cross(f));
            }
        }
        gradient[0] += force.x;
        gradient[1] += force.y;
        gradient[2] += force.z;
        let t = self.camera_from_wrist.translation;
        for k in 0..3 {
            gradient[3 + k] += self.rotation_axes[k].dot(moment - t.cross(force));
        }
    }
}
