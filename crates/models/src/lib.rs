//! The hand model at three levels of detail sharing one 30-DoF state (Du & Charbon, HSI 2008, §II.A–B,
//! eq. 3–8, 13), and depth rendering.
//!
//! - Skeleton: joint frames and fingertips from `mlfm-kinematics` ([`HandModel::kinematics`]).
//! - Ellipsoids: [`EllipsoidModel`], one per segment; posed ([`PosedEllipsoids`]) they give the quadric
//!   `Q` of eq. (4)–(5) ([`PosedEllipsoid::quadric`]) and their visible outline
//!   ([`visible_silhouette_into`], eq. 7–8, perspective or the paper's pseudo-orthographic), each point
//!   with its segment and local coordinates (eq. 13).
//! - Skin: [`SkinModel`], a watertight mesh generated from the hand shape with linear-blend-skinning
//!   weights (eq. 6); [`SkinModel::skin_into`] for any pose; [`SkinModel::vertex_jacobian`];
//!   [`SkinQuery`] for nearest-vertex and nearest-surface-point batches.
//! - Rendering: [`render_into`] casts rays through a [`PinholeCamera`] at a [`Scene`] of skin,
//!   ellipsoids and planes: z-depth and labels ([`DepthImage`]).
//! - Export: [`write_ply`], [`write_obj`], [`ellipsoid_mesh`].
//!
//! ```
//! use mlfm_kinematics::{Dof, HandPose, HandShape};
//! use mlfm_models::{HandModel, PinholeCamera, SilhouetteParams, visible_silhouette_into};
//!
//! let model = HandModel::new(&HandShape::default())?;
//! let mut pose = HandPose::default();
//! pose[Dof::WristTz] = 500.0;
//! pose[Dof::IndexPipFlexion] = 0.8;
//! let frames = model.kinematics.forward(&pose);
//! let ellipsoids = model.ellipsoids.pose(&frames);
//! let mut outline = Vec::new();
//! visible_silhouette_into(&ellipsoids, &PinholeCamera::vga(), &SilhouetteParams::default(), &mut outline);
//! assert!(!outline.is_empty());
//! let skin = model.skin.skin(&frames);
//! assert_eq!(skin.vertices.len(), model.skin.rest.vertices.len());
//! # Ok::<(), mlfm_models::Error>(())
//! ```
//!
//! `examples/model_figures.rs` draws docs/img/model_levels.png and docs/img/silhouette_overlay.png;
//! `benches/models.rs` times silhouettes, skinning, queries and rendering.

mod ellipsoid;
mod error;
mod export;
mod implicit;
mod query;
mod render;
mod silhouette;
mod skin;

pub use ellipsoid::{
    BREADTH_OF_HAND_BREADTH, CARPAL_OF_SIZE, EllipsoidModel, EllipsoidSpec, JOINT_OVERLAP, PALM_BREADTH_OF_SPACING,
    PALM_THICKNESS_OF_BREADTH, PosedEllipsoid, PosedEllipsoids, THICKNESS_OF_BREADTH,
};
pub use error::Error;
pub use export::{ellipsoid_mesh, write_obj, write_ply};
pub use implicit::TriangleMesh;
pub use mlfm_kinematics::PinholeCamera;
pub use query::{SkinQuery, SurfaceHit};
pub use render::{DepthImage, Hit, PLANE_LABEL, Plane, Scene, SceneBounds, ray_meets_box, render, render_into};
pub use silhouette::{Projection, SilhouetteParams, SilhouettePoint, visible_silhouette_into};
pub use skin::{
    Influences, JOINT_BLEND_OF_BREADTH, MAX_INFLUENCES, PALM_BLEND_OF_BREADTH, SkinModel, SkinnedMesh, TARGET_VERTICES,
    WEIGHT_FALLOFF_OF_BREADTH, skin_rest_pose,
};

use mlfm_kinematics::{HandKinematics, HandShape};

/// All three levels for one hand shape.
#[derive(Debug, Clone)]
pub struct HandModel {
    /// The skeleton (kinematic chain).
    pub kinematics: HandKinematics,
    /// The ellipsoids.
    pub ellipsoids: EllipsoidModel,
    /// The skinned polygon surface.
    pub skin: SkinModel,
}

impl HandModel {
    /// Builds every level from a hand shape.
    pub fn new(shape: &HandShape) -> Result<HandModel, Error> {
        let kinematics = HandKinematics::new(shape)?;
        let ellipsoids = EllipsoidModel::new(shape);
        let skin = SkinModel::new(&kinematics, &ellipsoids)?;
        Ok(HandModel { kinematics, ellipsoids, skin })
    }

    /// The same hand `factor` times the size: the shape's lengths, the ellipsoids and the skin's mesh
    /// scaled about the rest pose's origin, the skinning weights kept. The skin's construction is in
    /// proportion to the hand's breadth throughout (cell size, blend radii, weight falloff), so for a
    /// model from [`HandModel::new`] this is the model `new` builds for the scaled shape, to rounding,
    /// at a fraction of the cost (test `a_scaled_model_is_the_model_of_the_scaled_shape`).
    pub fn scaled(&self, factor: f64) -> Result<HandModel, Error> {
        let shape = self.kinematics.shape().scaled(factor)?;
        let kinematics = HandKinematics::new(&shape)?;
        let mut ellipsoids = self.ellipsoids.clone();
        for e in &mut ellipsoids.ellipsoids {
            e.center *= factor;
            e.radii *= factor;
        }
        let skin = self.skin.scaled(&kinematics, factor);
        Ok(HandModel { kinematics, ellipsoids, skin })
    }
}
