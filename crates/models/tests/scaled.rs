//! A scaled model against the model built for the scaled shape.
#![allow(clippy::unwrap_used)]

use mlfm_kinematics::{HandPose, HandShape};
use mlfm_models::HandModel;

#[test]
fn a_scaled_model_is_the_model_of_the_scaled_shape() {
    let base = HandModel::new(&HandShape::default()).unwrap();
    let mut pose = HandPose::default();
    pose.set_translation(glam::DVec3::new(10.0, -20.0, 480.0));
    for (k, x) in pose.0.iter_mut().enumerate().skip(6) {
        *x = 0.05 * (k % 7) as f64;
    }
    for factor in [0.85, 0.925, 1.075, 1.15, 0.965, 1.0175, 1.0213] {
        let built = HandModel::new(&HandShape::default().scaled(factor).unwrap()).unwrap();
        let scaled = base.scaled(factor).unwrap();
        assert_eq!(built.skin.rest.triangles, scaled.skin.rest.triangles, "factor {factor}: the same mesh");
        let far =
            |a: &[glam::DVec3], b: &[glam::DVec3]| a.iter().zip(b).map(|(p, q)| p.distance(*q)).fold(0.0, f64::max);
        assert!(far(&built.skin.rest.vertices, &scaled.skin.rest.vertices) < 1e-6, "factor {factor}");
        for (a, b) in built.skin.influences.iter().zip(&scaled.skin.influences) {
            assert_eq!((a.count, a.segments), (b.count, b.segments));
            assert!(a.weights.iter().zip(&b.weights).all(|(x, y)| (x - y).abs() < 1e-9));
        }
        for (a, b) in built.ellipsoids.ellipsoids.iter().zip(&scaled.ellipsoids.ellipsoids) {
            assert!(a.segment == b.segment && a.center.distance(b.center) < 1e-9 && a.radii.distance(b.radii) < 1e-9);
        }
        // posed: the same skin and the same fingertips
        let (fa, fb) = (built.kinematics.forward(&pose), scaled.kinematics.forward(&pose));
        assert!(far(&fa.fingertips, &fb.fingertips) < 1e-9);
        assert!(far(&built.skin.skin(&fa).vertices, &scaled.skin.skin(&fb).vertices) < 1e-6, "factor {factor}");
    }
}
