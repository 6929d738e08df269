//! Property tests of the three model levels and the renderer.
#![allow(clippy::needless_range_loop)]

use glam::{DVec3, DVec4};
use mlfm_kinematics::{DOF_COUNT, Dof, Finger, HandPose, HandShape, JointLimits, SegmentWrenches};
use mlfm_models::{
    HandModel, PLANE_LABEL, PinholeCamera, Plane, Projection, Scene, SilhouetteParams, SkinQuery, render,
    visible_silhouette_into,
};
use parry3d::query::PointQuery;
use proptest::prelude::*;
use std::sync::OnceLock;

fn model() -> &'static HandModel {
    static MODEL: OnceLock<HandModel> = OnceLock::new();
    MODEL.get_or_init(|| HandModel::new(&HandShape::default()).unwrap_or_else(|e| panic!("{e}")))
}

/// The skin and the ellipsoids of the model at `pose`, and a desk through (0, 0, 560) mm with normal
/// `normal`; with the skinned mesh.
fn skin_ellipsoids_and_desk(pose: &HandPose, normal: DVec3) -> (mlfm_models::SkinnedMesh, Scene) {
    let m = model();
    let frames = m.kinematics.forward(pose);
    let skinned = m.skin.skin(&frames);
    let scene = Scene::default()
        .with_skin(&m.skin, &skinned)
        .unwrap_or_else(|e| panic!("{e}"))
        .with_ellipsoids(m.ellipsoids.pose(&frames))
        .with_plane(Plane::through(DVec3::new(0.0, 0.0, 560.0), normal));
    (skinned, scene)
}

/// A random in-limit pose with the palm toward the camera's +z at 450–550 mm (camera above the desk).
fn pose() -> impl Strategy<Value = HandPose> {
    let limits = JointLimits::default();
    (
        proptest::collection::vec(0.0..=1.0f64, 24),
        -60.0..60.0f64,
        -60.0..60.0f64,
        450.0..550.0f64,
        -0.4..0.4f64,
        -0.4..0.4f64,
    )
        .prop_map(move |(u, tx, ty, tz, rx, ry)| {
            let mut p = HandPose::default();
            for (k, ui) in u.iter().enumerate() {
                let (lo, hi) = limits.range(Dof::ALL[k + 6]);
                p.0[k + 6] = lo + ui * (hi - lo);
            }
            p.set_translation(DVec3::new(tx, ty, tz));
            p.set_rotation_vector(DVec3::new(rx, ry, -std::f64::consts::FRAC_PI_2));
            p
        })
}

#[test]
fn the_skin_is_watertight_and_within_budget() {
    let m = model();
    let n = m.skin.rest.vertices.len();
    assert!((1000..=4000).contains(&n), "{n} vertices");
    assert!(m.skin.rest.is_watertight());
    assert!(m.skin.rest.volume() > 0.0, "outward orientation");
    for inf in &m.skin.influences {
        let total: f64 = inf.weights[..inf.count].iter().sum();
        assert!((total - 1.0).abs() < 1e-12 && inf.count >= 1);
    }
}

#[test]
fn rest_pose_skinning_reproduces_the_rest_mesh() {
    let m = model();
    let frames = m.kinematics.forward(&m.skin.rest_pose());
    let skinned = m.skin.skin(&frames);
    for (a, b) in skinned.vertices.iter().zip(&m.skin.rest.vertices) {
        assert!(a.distance(*b) < 1e-9, "{a} vs {b}");
    }
}

#[test]
fn ninety_degree_flexion_folds_no_triangle() {
    let m = model();
    let mut pose = m.skin.rest_pose();
    for f in [Finger::Index, Finger::Middle, Finger::Ring, Finger::Little] {
        pose.0[f.first_dof() + 2] = std::f64::consts::FRAC_PI_2; // MCP
        pose.0[f.first_dof() + 3] = std::f64::consts::FRAC_PI_2; // PIP
        pose.0[f.first_dof() + 4] = std::f64::consts::FRAC_PI_4; // DIP
    }
    pose[Dof::ThumbIpFlexion] = 1.2;
    let frames = m.kinematics.forward(&pose);
    let skinned = m.skin.skin(&frames);
    let rest = &m.skin.rest;
    let mut worst_ratio = f64::INFINITY;
    for t in &rest.triangles {
        let [a, b, c] = t.map(|i| rest.vertices[i as usize]);
        let [pa, pb, pc] = t.map(|i| skinned.vertices[i as usize]);
        let n0 = (b - a).cross(c - a);
        let n1 = (pb - pa).cross(pc - pa);
        // the rest normal carried by the dominant segment's rotation
        let inf = &m.skin.influences[t[0] as usize];
        let carried = skinned.transforms[inf.segments[0].index()].matrix3 * n0;
        assert!(carried.dot(n1) > 0.0, "triangle {t:?} inverted");
        worst_ratio = worst_ratio.min(n1.length() / n0.length());
    }
    assert!(worst_ratio > 0.05, "a triangle collapsed to {worst_ratio} of its area");
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(24))]

    #[test]
    fn a_vertex_weighted_to_one_segment_moves_rigidly_with_it(p in pose()) {
        let m = model();
        let frames = m.kinematics.forward(&p);
        let skinned = m.skin.skin(&frames);
        let rest_frames = m.kinematics.forward(&m.skin.rest_pose());
        for (i, inf) in m.skin.influences.iter().enumerate().step_by(7) {
            if inf.count == 1 {
                let s = inf.segments[0];
                let local = rest_frames.to_local(s, m.skin.rest.vertices[i]);
                prop_assert!(skinned.vertices[i].distance(frames.point(s, local)) < 1e-9);
            }
        }
    }

    #[test]
    fn skinning_listed_vertices_places_them_as_a_whole_skinning_does(a in pose(), b in pose(), picks in proptest::collection::vec(0u32..4000, 0..50)) {
        let m = model();
        let mut partial = m.skin.skin(&m.kinematics.forward(&a));
        let before = partial.vertices.clone();
        let frames = m.kinematics.forward(&b);
        m.skin.skin_vertices_into(&frames, &picks, &mut partial);
        let whole = m.skin.skin(&frames);
        prop_assert_eq!(&partial.transforms, &whole.transforms);
        for k in 0..whole.vertices.len() {
            // bit for bit where listed (indices past the mesh are ignored), untouched elsewhere
            let expected = if picks.contains(&(k as u32)) { whole.vertices[k] } else { before[k] };
            prop_assert_eq!(partial.vertices[k], expected);
        }
        // an empty mesh is skinned whole
        let mut empty = mlfm_models::SkinnedMesh::default();
        m.skin.skin_vertices_into(&frames, &picks, &mut empty);
        prop_assert_eq!(empty.vertices, whole.vertices);
    }

    #[test]
    fn skinned_vertex_jacobians_match_finite_differences(p in pose(), pick in 0usize..1000) {
        let m = model();
        let v = pick * m.skin.rest.vertices.len() / 1000;
        let frames = m.kinematics.forward(&p);
        let skinned = m.skin.skin(&frames);
        let jac = m.skin.vertex_jacobian(&frames, &skinned, v);
        let h = 1e-6;
        let (mut err2, mut norm2) = (0.0, 0.0);
        for j in 0..DOF_COUNT {
            let (mut a, mut b) = (p, p);
            a.0[j] += h;
            b.0[j] -= h;
            let fd = (m.skin.skin(&m.kinematics.forward(&a)).vertices[v] - m.skin.skin(&m.kinematics.forward(&b)).vertices[v]) / (2.0 * h);
            let an = DVec3::new(jac[0][j], jac[1][j], jac[2][j]);
            err2 += (an - fd).length_squared();
            norm2 += fd.length_squared();
        }
        prop_assert!((err2 / norm2).sqrt() < 1e-6);
        // the same Jacobian's transpose through per-segment wrenches, for a few vertices at once
        let r = DVec3::new(0.3, -1.2, 0.7);
        let picks = [v, (v + 311) % m.skin.rest.vertices.len(), (v + 977) % m.skin.rest.vertices.len()];
        let mut wrenches = SegmentWrenches::default();
        let mut expected = [0.0; DOF_COUNT];
        for k in picks {
            m.skin.accumulate_vertex_gradient(&frames, &skinned, k, r, &mut expected);
            m.skin.accumulate_vertex_wrench(&skinned, k, r, &mut wrenches);
        }
        let mut got = [0.0; DOF_COUNT];
        frames.accumulate_wrenches(&wrenches, &mut got);
        for j in 0..DOF_COUNT {
            prop_assert!((got[j] - expected[j]).abs() <= 1e-9 * (1.0 + expected[j].abs()), "dof {}: {} vs {}", j, got[j], expected[j]);
        }
    }

    #[test]
    fn silhouette_points_lie_on_their_ellipsoid_and_on_the_outline(p in pose(), ortho in any::<bool>()) {
        let m = model();
        let frames = m.kinematics.forward(&p);
        let posed = m.ellipsoids.pose(&frames);
        let projection = if ortho { Projection::Orthographic { z0_mm: p[Dof::WristTz] } } else { Projection::Perspective };
        let params = SilhouetteParams { projection, ..SilhouetteParams::default() };
        let mut out = Vec::new();
        visible_silhouette_into(&posed, &PinholeCamera::vga(), &params, &mut out);
        prop_assert!(!out.is_empty());
        for s in &out {
            let e = &posed.items[s.ellipsoid];
            let q = e.quadric();
            let x = DVec4::new(s.position.x, s.position.y, s.position.z, 1.0);
            // scale-free: XᵀQX in the ellipsoid's unit coordinates is |A⁻¹X|² − 1
            prop_assert!((x.dot(q * x)).abs() < 1e-9, "XᵀQX = {}", x.dot(q * x));
            prop_assert!(e.implicit(s.position).abs() < 1e-9);
            if ortho {
                // eq. (8): the quadratic in z through (u, v) has a double root: discriminant 0,
                // normalised by q33 and the ellipsoid's size
                let (u, v) = (s.position.x, s.position.y);
                let qq = |i: usize, j: usize| q.col(j)[i];
                let b = qq(0, 2) * u + qq(1, 2) * v + qq(2, 3);
                let g = qq(0, 0) * u * u + qq(1, 1) * v * v + 2.0 * qq(0, 1) * u * v + 2.0 * qq(0, 3) * u + 2.0 * qq(1, 3) * v + qq(3, 3);
                let disc = b * b - qq(2, 2) * g;
                prop_assert!(disc.abs() / (qq(2, 2) * qq(2, 2)) < 1e-9 * e.spec.radii.max_element().powi(2), "discriminant {disc}");
                // and the contour point's depth is −b/q33
                prop_assert!((s.position.z + b / qq(2, 2)).abs() < 1e-6);
            } else {
                // perspective: the viewing ray is tangent, OᵀQX = 0 with O the camera centre
                let o = DVec4::new(0.0, 0.0, 0.0, 1.0);
                prop_assert!(o.dot(q * x).abs() < 1e-9);
            }
            // the local coordinates map back to the point (eq. 13)
            prop_assert!(frames.point(s.segment, s.local).distance(s.position) < 1e-9);
        }
    }

    #[test]
    fn no_visible_silhouette_point_is_hidden_by_a_nearer_ellipsoid(p in pose()) {
        let m = model();
        let posed = m.ellipsoids.pose(&m.kinematics.forward(&p));
        let mut out = Vec::new();
        visible_silhouette_into(&posed, &PinholeCamera::vga(), &SilhouetteParams::default(), &mut out);
        for s in &out {
            for (j, e) in posed.items.iter().enumerate() {
                if j == s.ellipsoid {
                    continue;
                }
                // not inside another ellipsoid, and no other ellipsoid on the segment camera → point
                prop_assert!(e.implicit(s.position) >= -1e-9);
                prop_assert!(e.ray_hit(DVec3::ZERO, s.position, 0.0, 1.0 - 1e-6).is_none());
            }
        }
    }

    #[test]
    fn nearest_queries_agree_with_brute_force(p in pose(), offsets in proptest::collection::vec((-30.0..30.0f64, -30.0..30.0f64, -30.0..30.0f64), 16)) {
        let m = model();
        let skinned = m.skin.skin(&m.kinematics.forward(&p));
        let query = SkinQuery::new(&skinned, &m.skin.rest).unwrap_or_else(|e| panic!("{e}"));
        let points: Vec<DVec3> = offsets.iter().enumerate().map(|(k, (x, y, z))| skinned.vertices[k * 97 % skinned.vertices.len()] + DVec3::new(*x, *y, *z)).collect();
        let oracle_mesh = parry3d::shape::TriMesh::new(
            skinned.vertices.iter().map(|v| v.as_vec3()).collect(),
            m.skin.rest.triangles.clone(),
        )
        .unwrap_or_else(|e| panic!("{e:?}"));
        let mut nearest = Vec::new();
        query.nearest_vertices(&points, &mut nearest);
        let mut hits = Vec::new();
        query.nearest_surface_points(&points, &mut hits);
        for (k, q) in points.iter().enumerate() {
            let brute = skinned.vertices.iter().map(|v| v.distance_squared(*q)).fold(f64::INFINITY, f64::min);
            prop_assert!((skinned.vertices[nearest[k] as usize].distance_squared(*q) - brute).abs() < 1e-9);
            // the surface is never farther than the nearest vertex
            prop_assert!(hits[k].point.distance(*q) <= brute.sqrt() + 1e-9);
            // and the hit lies on its triangle at the distance an independent query finds (parry3d's
            // BVH in f32: 1e-3 mm slack)
            let [a, b, c] = m.skin.rest.triangles[hits[k].triangle as usize].map(|i| skinned.vertices[i as usize]);
            let normal = (b - a).cross(c - a).normalize();
            prop_assert!((hits[k].point - a).dot(normal).abs() < 1e-6);
            let oracle = oracle_mesh.distance_to_local_point(q.as_vec3(), false) as f64;
            prop_assert!((hits[k].point.distance(*q) - oracle).abs() < 1e-3, "{} vs {oracle}", hits[k].point.distance(*q));
        }
    }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(24))]

    #[test]
    fn casting_within_the_objects_boxes_finds_the_same_hits(
        p in pose(),
        rays in proptest::collection::vec((-300.0..300.0f64, -300.0..300.0f64, -300.0..300.0f64, -1.0..1.0f64, -1.0..1.0f64, 0.2..1.0f64), 64),
    ) {
        // the posed skin, its ellipsoids (as a forearm would be) and a desk, cast from anywhere (a
        // projector's centre), aimed near the hand or anywhere
        let (skinned, scene) = skin_ellipsoids_and_desk(&p, DVec3::new(0.0, -0.3, -1.0).normalize());
        let bounds = scene.bounds();
        let mut on_hand = 0;
        for (k, (x, y, z, dx, dy, dz)) in rays.iter().enumerate() {
            let origin = DVec3::new(*x, *y, *z * 0.5);
            // every other ray aimed at a vertex of the skin (it meets the hand), the rest anywhere
            let vertex = skinned.vertices[k * 97 % skinned.vertices.len()];
            let dir = if k % 2 == 0 { vertex - origin } else { DVec3::new(*dx, *dy, *dz) };
            for t_max in [f64::INFINITY, 400.0] {
                let hit = scene.cast(origin, dir, t_max);
                on_hand += usize::from(hit.is_some_and(|h| h.label < PLANE_LABEL));
                prop_assert_eq!(scene.cast_bounded(&bounds, origin, dir, t_max), hit);
            }
        }
        prop_assert!(on_hand >= 32, "{on_hand} rays met the hand");
    }
}

#[test]
fn rendered_depth_of_an_ellipsoid_is_analytic() {
    // one sphere of radius 40 mm at 500 mm, seen by the VGA camera: z = cz − sqrt(r² − ρ²) along each ray
    let m = model();
    let mut posed = m.ellipsoids.pose(&m.kinematics.forward(&HandPose::default()));
    posed.items.truncate(1);
    let center = DVec3::new(10.0, -5.0, 500.0);
    let radius = 40.0;
    let e = &mut posed.items[0];
    e.camera_from_unit =
        glam::DAffine3 { matrix3: glam::DMat3::from_diagonal(DVec3::splat(radius)), translation: center };
    e.unit_from_camera = e.camera_from_unit.inverse();
    let camera = PinholeCamera::vga();
    let scene =
        Scene::default().with_ellipsoids(posed).with_plane(Plane::through(DVec3::new(0.0, 0.0, 600.0), DVec3::Z));
    let image = render(&scene, &camera, false);
    let mut checked = 0;
    for row in 0..camera.height {
        for col in 0..camera.width {
            let d = camera.ray(col as f64, row as f64);
            // analytic ray–sphere
            let a = d.length_squared();
            let b = d.dot(center);
            let c = center.length_squared() - radius * radius;
            let disc = b * b - a * c;
            let z = image.depth[row * camera.width + col] as f64;
            if disc > 1e-6 {
                let t = (b - disc.sqrt()) / a;
                assert!((z - t).abs() < 0.01, "pixel ({col}, {row}): {z} vs {t}");
                assert_eq!(image.labels[row * camera.width + col], 1);
                checked += 1;
            } else if disc < -1e-3 {
                assert!((z - 600.0).abs() < 0.01);
                assert_eq!(image.labels[row * camera.width + col], PLANE_LABEL);
            }
        }
    }
    assert!(checked > 5_000, "{checked} sphere pixels");
}

#[test]
fn skin_renders_in_front_of_the_desk() {
    let m = model();
    let mut p = HandPose::default();
    p.set_translation(DVec3::new(0.0, 60.0, 480.0));
    p.set_rotation_vector(DVec3::new(0.0, 0.0, -std::f64::consts::FRAC_PI_2));
    let frames = m.kinematics.forward(&p);
    let skinned = m.skin.skin(&frames);
    let scene = Scene::default()
        .with_skin(&m.skin, &skinned)
        .unwrap_or_else(|e| panic!("{e}"))
        .with_plane(Plane::through(DVec3::new(0.0, 0.0, 520.0), DVec3::Z));
    let image = render(&scene, &PinholeCamera::vga(), true);
    let hand = image.labels.iter().filter(|l| **l >= 1 && **l <= 20).count();
    assert!(hand > 5000, "{hand} hand pixels");
    for (z, l) in image.depth.iter().zip(&image.labels) {
        if *l >= 1 && *l <= 20 {
            assert!(*z > 440.0 && *z < 520.0);
        }
    }
    assert_eq!(image, render(&scene, &PinholeCamera::vga(), false), "rayon changes nothing");
}

#[test]
fn rendering_on_rayon_threads_matches_one_thread_bit_for_bit() {
    let mut p = HandPose::default();
    p[Dof::WristTz] = 480.0;
    p[Dof::IndexPipFlexion] = 0.9;
    let (_, scene) = skin_ellipsoids_and_desk(&p, DVec3::new(0.0, -0.3, 1.0));
    let camera = PinholeCamera::vga();
    let (serial, parallel) = (render(&scene, &camera, false), render(&scene, &camera, true));
    assert!(serial.depth.iter().any(|z| *z > 0.0));
    assert!(serial.depth.iter().zip(&parallel.depth).all(|(a, b)| a.to_bits() == b.to_bits()));
    assert_eq!(serial.labels, parallel.labels);
}
