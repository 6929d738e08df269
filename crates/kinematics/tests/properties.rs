//! Property tests of the kinematic chain: analytic Jacobians against finite differences, rigidity,
//! sparsity, limits, mirroring.

use glam::{DAffine3, DVec3};
use mlfm_kinematics::{
    AttachedPoint, Bone, DOF_COUNT, Dof, Finger, HandKinematics, HandPose, HandShape, JointLimits, Segment,
    SegmentWrenches, Side, so3,
};
use proptest::prelude::*;

fn kin(side: Side) -> HandKinematics {
    let shape = HandShape::from_dimensions(side, 189.0, 84.0).unwrap_or_else(|e| panic!("{e}"));
    HandKinematics::new(&shape).unwrap_or_else(|e| panic!("{e}"))
}

/// A random state inside the default limits, anywhere in front of the camera, any orientation.
fn in_limit_pose() -> impl Strategy<Value = HandPose> {
    let limits = JointLimits::default();
    let joints = proptest::collection::vec(0.0..=1.0f64, 24);
    let t = (-300.0..300.0f64, -300.0..300.0f64, 200.0..900.0f64);
    let r = (-1.0..1.0f64, -1.0..1.0f64, -1.0..1.0f64, 0.0..3.0f64);
    (joints, t, r).prop_map(move |(u, (tx, ty, tz), (rx, ry, rz, angle))| {
        let mut pose = HandPose::default();
        for (k, ui) in u.iter().enumerate() {
            let (lo, hi) = limits.range(Dof::ALL[k + 6]);
            pose.0[k + 6] = lo + ui * (hi - lo);
        }
        pose.set_translation(DVec3::new(tx, ty, tz));
        let axis = DVec3::new(rx, ry, rz).normalize_or(DVec3::Z);
        pose.set_rotation_vector(axis * angle);
        pose
    })
}

fn segment() -> impl Strategy<Value = Segment> {
    (0..Segment::ALL.len()).prop_map(|i| Segment::ALL[i])
}

fn local_point() -> impl Strategy<Value = DVec3> {
    (-30.0..30.0f64, -15.0..15.0f64, -15.0..15.0f64).prop_map(|(x, y, z)| DVec3::new(x, y, z))
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(96))]

    /// Per-segment wrenches give the same `Σ Jᵀ v` as the point Jacobians one by one.
    #[test]
    fn wrenches_match_point_jacobians(
        pose in in_limit_pose(),
        points in proptest::collection::vec((segment(), local_point(), local_point()), 1..40),
    ) {
        let frames = kin(Side::Right).forward(&pose);
        let mut wrenches = SegmentWrenches::default();
        let mut expected = [0.0; DOF_COUNT];
        for (segment, local, v) in &points {
            let (p, jac) = frames.attached_jacobian(&AttachedPoint { segment: *segment, local: *local });
            jac.accumulate_transpose(*v, &mut expected);
            wrenches.add(*segment, p, *v);
        }
        let mut got = [0.0; DOF_COUNT];
        frames.accumulate_wrenches(&wrenches, &mut got);
        let scale = points.iter().map(|(_, _, v)| v.length()).sum::<f64>() * 1e3;
        for j in 0..DOF_COUNT {
            prop_assert!((got[j] - expected[j]).abs() <= 1e-12 * scale, "dof {}: {} vs {}", j, got[j], expected[j]);
        }
    }

    #[test]
    fn jacobian_matches_central_differences(pose in in_limit_pose(), seg in segment(), local in local_point(), left in any::<bool>()) {
        let kin = kin(if left { Side::Left } else { Side::Right });
        let frames = kin.forward(&pose);
        let point = AttachedPoint { segment: seg, local };
        let (_, jac) = frames.attached_jacobian(&point);
        let dense = jac.to_dense();
        let h = 1e-5;
        let mut err2 = 0.0;
        let mut norm2 = 0.0;
        for (j, dof) in Dof::ALL.iter().enumerate() {
            let mut plus = pose;
            let mut minus = pose;
            plus.0[j] += h;
            minus.0[j] -= h;
            let fd = (kin.forward(&plus).point(seg, local) - kin.forward(&minus).point(seg, local)) / (2.0 * h);
            let an = DVec3::new(dense[0][j], dense[1][j], dense[2][j]);
            prop_assert_eq!(an, jac.column(*dof));
            err2 += (an - fd).length_squared();
            norm2 += fd.length_squared();
        }
        let rel = (err2 / norm2).sqrt();
        prop_assert!(rel <= 1e-6, "relative Jacobian error {rel:e} on {seg:?}");
    }

    #[test]
    fn columns_of_joints_not_above_the_point_are_exactly_zero(pose in in_limit_pose(), seg in segment(), local in local_point()) {
        let kin = kin(Side::Right);
        let frames = kin.forward(&pose);
        let (p, jac) = frames.attached_jacobian(&AttachedPoint { segment: seg, local });
        let dense = jac.to_dense();
        for dof in Dof::ALL.iter().skip(6) {
            if seg.chain_dofs().contains(dof) {
                continue;
            }
            prop_assert_eq!([dense[0][dof.index()], dense[1][dof.index()], dense[2][dof.index()]], [0.0; 3]);
            // and moving that joint really leaves the point where it is
            let mut moved = pose;
            moved[*dof] += 0.3;
            prop_assert_eq!(kin.forward(&moved).point(seg, local), p);
        }
    }

    #[test]
    fn bone_lengths_do_not_depend_on_the_state(pose in in_limit_pose(), left in any::<bool>()) {
        let kin = kin(if left { Side::Left } else { Side::Right });
        let frames = kin.forward(&pose);
        let shape = kin.shape();
        for f in Finger::ALL {
            let first = f.first_dof() - 6;
            // joint origins along the chain where a bone ends: TM/CMC -> MCP -> PIP(IP) -> DIP -> tip
            let ends: Vec<DVec3> = match f {
                Finger::Thumb => vec![frames.joint_origin(0), frames.joint_origin(2), frames.joint_origin(3), frames.fingertip(f)],
                _ => vec![frames.joint_origin(first), frames.joint_origin(first + 1), frames.joint_origin(first + 3), frames.joint_origin(first + 4), frames.fingertip(f)],
            };
            let bones: &[Bone] = match f {
                Finger::Thumb => &[Bone::Metacarpal, Bone::Proximal, Bone::Distal],
                _ => &[Bone::Metacarpal, Bone::Proximal, Bone::Middle, Bone::Distal],
            };
            for (k, bone) in bones.iter().enumerate() {
                let expected = shape.bone_length(f, *bone).unwrap_or(f64::NAN);
                let got = ends[k].distance(ends[k + 1]);
                prop_assert!((got - expected).abs() < 1e-9, "{f:?} {bone:?}: {got} vs {expected}");
            }
        }
    }

    #[test]
    fn clamped_states_lie_inside_the_limits(values in proptest::collection::vec(-20.0..20.0f64, DOF_COUNT)) {
        let limits = JointLimits::default();
        let pose = HandPose::try_from_slice(&values).unwrap_or_else(|e| panic!("{e}"));
        let clamped = limits.clamp(&pose);
        prop_assert!(limits.contains(&clamped));
        // the rotation is the same rotation
        let d = so3::exp(pose.rotation_vector()) - so3::exp(clamped.rotation_vector());
        prop_assert!(d.to_cols_array().iter().all(|v| v.abs() < 1e-9));
        // a clamped state clamps to itself
        prop_assert_eq!(limits.clamp(&clamped), clamped);
    }

    #[test]
    fn a_global_rigid_motion_moves_every_joint_rigidly(pose in in_limit_pose(), axis in (-1.0..1.0f64, -1.0..1.0f64, 0.1..1.0f64), angle in -1.5..1.5f64, shift in (-100.0..100.0f64, -100.0..100.0f64, -100.0..100.0f64)) {
        let kin = kin(Side::Right);
        let motion = DAffine3 {
            matrix3: so3::exp(DVec3::new(axis.0, axis.1, axis.2).normalize() * angle),
            translation: DVec3::new(shift.0, shift.1, shift.2),
        };
        let before = kin.forward(&pose);
        let moved_wrist = motion * before.camera_from_wrist;
        let mut moved = pose;
        moved.set_translation(moved_wrist.translation);
        moved.set_rotation_vector(so3::log(moved_wrist.matrix3));
        let after = kin.forward(&moved);
        for ((_, a), (_, b)) in before.named_joints().iter().zip(after.named_joints().iter()) {
            prop_assert!((motion.transform_point3(*a) - *b).length() < 1e-8);
        }
        for f in Finger::ALL {
            prop_assert!((motion.transform_point3(before.fingertip(f)) - after.fingertip(f)).length() < 1e-8);
        }
    }

    #[test]
    fn the_left_hand_is_the_mirror_of_the_right(pose in in_limit_pose()) {
        let right = kin(Side::Right);
        let left = kin(Side::Left);
        let mut local = pose;
        local.set_translation(DVec3::ZERO);
        local.set_rotation_vector(DVec3::ZERO);
        let r = right.forward(&local);
        let l = left.forward(&local);
        for f in Finger::ALL {
            let a = r.fingertip(f);
            let b = l.fingertip(f);
            prop_assert!((a * DVec3::new(1.0, -1.0, 1.0) - b).length() < 1e-9);
        }
    }
}

#[test]
fn rest_pose_is_a_flat_hand_of_the_right_size() {
    let kin = kin(Side::Right);
    let frames = kin.forward(&HandPose::default());
    let middle = frames.fingertip(Finger::Middle);
    // wrist crease to middle fingertip is the hand length; our wrist centre sits at the crease
    assert!((middle.length() - 189.0).abs() < 1.5, "middle tip at {middle}");
    // flat: fingers lie in the palm plane, the thumb comes out of it toward the palm
    for f in [Finger::Index, Finger::Middle, Finger::Ring, Finger::Little] {
        assert!(frames.fingertip(f).z.abs() < 1e-9);
    }
    assert!(frames.fingertip(Finger::Thumb).z > 10.0);
    // the thumb is on the radial side (y < 0 for a right hand), the little finger on the ulnar side
    assert!(frames.fingertip(Finger::Thumb).y < frames.fingertip(Finger::Index).y);
    assert!(frames.fingertip(Finger::Little).y > frames.fingertip(Finger::Ring).y);
}

#[test]
fn flexion_curls_toward_the_palm() {
    let kin = kin(Side::Right);
    for f in Finger::ALL {
        let mut pose = HandPose::default();
        let flex = match f {
            Finger::Thumb => Dof::ThumbMcpFlexion,
            _ => Dof::ALL[f.first_dof() + 2],
        };
        pose[flex] = 0.5;
        let rest = kin.forward(&HandPose::default()).fingertip(f);
        let bent = kin.forward(&pose).fingertip(f);
        assert!(bent.z > rest.z + 5.0, "{f:?}: {rest} -> {bent}");
    }
}

#[test]
fn abduction_spreads_away_from_the_middle_finger() {
    let kin = kin(Side::Right);
    let rest = kin.forward(&HandPose::default());
    let mut pose = HandPose::default();
    pose[Dof::IndexMcpAbduction] = 0.2;
    pose[Dof::LittleMcpAbduction] = 0.2;
    let spread = kin.forward(&pose);
    assert!(spread.fingertip(Finger::Index).y < rest.fingertip(Finger::Index).y - 5.0);
    assert!(spread.fingertip(Finger::Little).y > rest.fingertip(Finger::Little).y + 5.0);
}

#[test]
fn jacobian_transpose_product_matches_dense() {
    let kin = kin(Side::Right);
    let mut pose = HandPose::default();
    pose[Dof::WristTz] = 500.0;
    pose.set_rotation_vector(DVec3::new(0.3, -0.2, 1.0));
    pose[Dof::RingPipFlexion] = 0.7;
    let frames = kin.forward(&pose);
    let (_, jac) =
        frames.attached_jacobian(&AttachedPoint { segment: Segment::RingMiddle, local: DVec3::new(5.0, 2.0, 3.0) });
    let v = DVec3::new(0.3, -1.0, 2.0);
    let mut g = [0.0; DOF_COUNT];
    jac.accumulate_transpose(v, &mut g);
    let dense = jac.to_dense();
    for j in 0..DOF_COUNT {
        let expected = dense[0][j] * v.x + dense[1][j] * v.y + dense[2][j] * v.z;
        assert!((g[j] - expected).abs() < 1e-12);
    }
}

#[test]
fn shapes_round_trip_through_json() {
    let shape = HandShape::default().scaled(0.9).unwrap_or_else(|e| panic!("{e}"));
    let text = serde_json::to_string(&shape).unwrap_or_else(|e| panic!("{e}"));
    let back: HandShape = serde_json::from_str(&text).unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(back, shape);
}
