//! Benchmarks of the model levels: visible silhouettes, skinning, nearest-point queries, depth rendering.
//!
//! `cargo bench -p mlfm-models` (one core unless the name says rayon).

use std::hint::black_box;

use glam::DVec3;
use mlfm_kinematics::{Dof, HandFrames, HandPose, HandShape};
use mlfm_models::{
    HandModel, PinholeCamera, Plane, PosedEllipsoids, Scene, SilhouetteParams, SkinQuery, SkinnedMesh, render_into,
    visible_silhouette_into,
};

fn main() {
    divan::main();
}

fn typing_pose() -> HandPose {
    let mut p = HandPose::default();
    p.set_translation(DVec3::new(0.0, 60.0, 480.0));
    p.set_rotation_vector(DVec3::new(0.25, 0.0, -std::f64::consts::FRAC_PI_2));
    for f in [10usize, 15, 20, 25] {
        p.0[f + 2] = 0.4;
        p.0[f + 3] = 0.7;
        p.0[f + 4] = 0.3;
    }
    p[Dof::ThumbMcpFlexion] = 0.3;
    p
}

struct Fixture {
    model: HandModel,
    frames: HandFrames,
    posed: PosedEllipsoids,
    skinned: SkinnedMesh,
}

fn fixture() -> Fixture {
    let model = HandModel::new(&HandShape::default()).unwrap_or_else(|e| panic!("{e}"));
    let frames = model.kinematics.forward(&typing_pose());
    let posed = model.ellipsoids.pose(&frames);
    let skinned = model.skin.skin(&frames);
    Fixture { model, frames, posed, skinned }
}

#[divan::bench]
fn visible_silhouettes_whole_hand(bencher: divan::Bencher) {
    let f = fixture();
    let camera = PinholeCamera::vga();
    let params = SilhouetteParams::default();
    let mut out = Vec::with_capacity(1024);
    bencher.bench_local(|| {
        visible_silhouette_into(black_box(&f.posed), &camera, &params, &mut out);
        black_box(out.len())
    });
}

#[divan::bench]
fn skin_whole_mesh(bencher: divan::Bencher) {
    let f = fixture();
    let mut out = f.skinned.clone();
    bencher.bench_local(|| {
        f.model.skin.skin_into(black_box(&f.frames), &mut out);
        black_box(out.vertices.len())
    });
}

fn query_points(f: &Fixture) -> Vec<DVec3> {
    (0..256)
        .map(|k| {
            let v = f.skinned.vertices[k * 37 % f.skinned.vertices.len()];
            v + DVec3::new((k % 7) as f64 - 3.0, (k % 5) as f64 - 2.0, (k % 3) as f64 * 2.0 - 2.0)
        })
        .collect()
}

#[divan::bench]
fn nearest_surface_points_256(bencher: divan::Bencher) {
    let f = fixture();
    let query = SkinQuery::new(&f.skinned, &f.model.skin.rest).unwrap_or_else(|e| panic!("{e}"));
    let points = query_points(&f);
    let mut out = Vec::with_capacity(256);
    bencher.bench_local(|| {
        query.nearest_surface_points(black_box(&points), &mut out);
        black_box(out.len())
    });
}

#[divan::bench]
fn nearest_vertices_256(bencher: divan::Bencher) {
    let f = fixture();
    let query = SkinQuery::new(&f.skinned, &f.model.skin.rest).unwrap_or_else(|e| panic!("{e}"));
    let points = query_points(&f);
    let mut out = Vec::with_capacity(256);
    bencher.bench_local(|| {
        query.nearest_vertices(black_box(&points), &mut out);
        black_box(out.len())
    });
}

#[divan::bench]
fn build_skin_query(bencher: divan::Bencher) {
    let f = fixture();
    bencher.bench_local(|| {
        SkinQuery::new(black_box(&f.skinned), &f.model.skin.rest).map(|q| black_box(q).nearest_vertex(DVec3::ZERO))
    });
}

/// The whole model from a hand shape: the skeleton, the ellipsoids and the skin meshed from their blended
/// field (what `mlfm track` pays once per hand length it tries).
#[divan::bench(sample_count = 10)]
fn build_hand_model(bencher: divan::Bencher) {
    let shape = HandShape::default();
    bencher.bench_local(|| HandModel::new(black_box(&shape)).map(|m| m.skin.rest.vertices.len()));
}

fn desk_scene(f: &Fixture) -> Scene {
    Scene::default()
        .with_skin(&f.model.skin, &f.skinned)
        .unwrap_or_else(|e| panic!("{e}"))
        .with_plane(Plane::through(DVec3::new(0.0, 0.0, 520.0), DVec3::new(0.0, -0.3, 1.0)))
}

#[divan::bench(args = [false, true])]
fn render_skin_and_desk_640x480(bencher: divan::Bencher, rayon: bool) {
    let f = fixture();
    let scene = desk_scene(&f);
    let camera = PinholeCamera::vga();
    let mut out = mlfm_models::DepthImage::default();
    bencher.bench_local(|| {
        render_into(black_box(&scene), &camera, rayon, &mut out);
        black_box(out.depth.len())
    });
}

#[divan::bench(args = [false, true])]
fn render_ellipsoids_and_desk_640x480(bencher: divan::Bencher, rayon: bool) {
    let f = fixture();
    let scene = Scene::default()
        .with_ellipsoids(f.posed.clone())
        .with_plane(Plane::through(DVec3::new(0.0, 0.0, 520.0), DVec3::new(0.0, -0.3, 1.0)));
    let camera = PinholeCamera::vga();
    let mut out = mlfm_models::DepthImage::default();
    bencher.bench_local(|| {
        render_into(black_box(&scene), &camera, rayon, &mut out);
        black_box(out.depth.len())
    });
}

/// The same queries through parry3d's BVH (f32), for comparison.
#[divan::bench]
fn nearest_surface_points_256_parry(bencher: divan::Bencher) {
    use parry3d::query::PointQuery;
    let f = fixture();
    let mesh = parry3d::shape::TriMesh::new(
        f.skinned.vertices.iter().map(|v| v.as_vec3()).collect(),
        f.model.skin.rest.triangles.clone(),
    )
    .unwrap_or_else(|e| panic!("{e:?}"));
    let points: Vec<glam::Vec3> = query_points(&f).iter().map(|p| p.as_vec3()).collect();
    bencher.bench_local(|| points.iter().map(|p| mesh.project_local_point(*black_box(p), false).point.x).sum::<f32>());
}
