//! Synthetic typing sequences (the generator behind `cargo xtask synth` and `mlfm demo`): a typing
//! motion from text, rendered by ray casting into the sequence format with ground truth, through a depth
//! sensor noise model. Only the generator knows the truth; the tracker reads its files like a sensor's.
//!
//! **Not the tracker's hand.** The generating hand is perturbed from the default shape, seeded: hand
//! length and breadth ×(1 ± 3 %) on top of `hand_scale`, every bone length ×(1 ± 6 %), every
//! ellipsoid radius of the skin's blend ×(1 ± 8 %) (so the skin surface is another one), every
//! metacarpal rotated about its long axis by a constant CMC twist within half its joint range (index
//! and middle ±2.5°, ring ±5°, little ±7.5°; the tracker's prior prefers none), and the forearm is an
//! extra ellipsoid the tracker's model does not have.
//!
//! **Scene.** Camera 640×480, fx = fy = 575 px (or `SynthParams::camera`); the desk 450–550 mm away
//! along the optical axis, tilted 15–25° (seeded); the keyboard of the sequence format lies on it, the
//! typist toward the image bottom, and the forearm leaves through the bottom border.
//!
//! **Motion** (`kind = typing`): the right hand types the whole layout (finger per column, the left half
//! mirrored, space with the thumb; [`crate::finger_for_key`]). Per key, 150–300 ms (seeded), longer
//! when the hand has far to go (it glides at 0.6 m/s at most): the hand moves so the chosen finger's
//! contact point lies on the key centre, the finger flexes (MCP, PIP, DIP
//! together; the wrist lowers only if the joint limits do not reach) until its tip touches the surface,
//! holds, lifts; the neighbouring fingers flex a quarter as much in sympathy, and any finger that the
//! press would push into the desk (a neighbour, as the hand lowers for a short finger) is extended
//! until its tip clears it by 3 mm. The hand hovers with the lowest fingertip 12 mm above the keys,
//! with a 1 mm tremor.
//!
//! **Sensor noise** (`noise`: 0 none, 1 like a structured-light or ToF camera at 0.5 m, 2 twice as
//! bad): z-dependent Gaussian noise σ = 1.1 mm·(z / 500 mm)², a +0.1 % depth-scale bias, dropouts at
//! depth edges (> 10 mm step, p = 0.4) and grazing angles (beyond 75°, p = 0.6), flying pixels at edges
//! (p = 0.1, a depth between the two sides), a few random holes of 2–4 px radius, 1 mm quantisation.

use glam::{DMat3, DVec3};
use mlfm_kinematics::{Bone, Dof, Finger, HandFrames, HandPose, HandShape, JointLimits, Segment, Side};
use mlfm_models::{
    DepthImage, EllipsoidModel, EllipsoidSpec, HandModel, PinholeCamera, Plane, PosedEllipsoid, PosedEllipsoids, Scene,
    SkinModel, render_into,
};

use crate::keyboard::{Keyboard, finger_for_key};
use std::path::Path;

use crate::sequence::{KeyEvent, camera_json, depth_path, fingertips_json, round3, write_depth_png, write_lines};

/// A small seeded generator (SplitMix64) for reproducible scenes and noise.
#[derive(Debug, Clone)]
pub struct Rng(u64);

impl Rng {
    /// A generator from a seed.
    pub fn new(seed: u64) -> Rng {
        Rng(seed ^ 0x6d6c_666d)
    }
    /// Uniform in [0, 1).
    pub fn uniform(&mut self) -> f64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        ((z ^ (z >> 31)) >> 11) as f64 / (1u64 << 53) as f64
    }
    /// Uniform in [a, b).
    pub fn range(&mut self, a: f64, b: f64) -> f64 {
        a + (b - a) * self.uniform()
    }
    /// Standard normal (Box–Muller).
    pub fn normal(&mut self) -> f64 {
        let (u, v) = (self.uniform().max(1e-300), self.uniform());
        (-2.0 * u.ln()).sqrt() * (std::f64::consts::TAU * v).cos()
    }
}

/// What the hand does.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum MotionKind {
    /// Types the text.
    Typing,
    /// Hovers still (tremor only) for as many frames as typing the text would take.
    Static,
    /// Waves: the hand sweeps over the keyboard, turns, the fingers flex and spread, nothing typed.
    Wave,
    /// Types the text, but halfway the hand leaves the image for half a second and comes back.
    Occlusion,
    /// Frames with no hand at all: an empty desk for a second, the hand appears and types half the
    /// text, is gone for a second, types the rest, and is gone for the last half second.
    Absent,
    /// A fist (every finger curled in, no fingertip to see) drifting over the keyboard; nothing typed.
    Fist,
    /// The hand held flat, fingers extended and spread, drifting over the keyboard while it turns about
    /// its long axis from palm down to palm up (facing the camera) and back; nothing typed. For the
    /// feature extraction's targets on extended fingers, with the palm either way.
    Spread,
}

impl MotionKind {
    /// Parses `typing|static|wave|occlusion|absent|fist|spread`.
    pub fn parse(s: &str) -> Option<MotionKind> {
        Some(match s {
            "typing" => MotionKind::Typing,
            "static" => MotionKind::Static,
            "wave" => MotionKind::Wave,
            "occlusion" => MotionKind::Occlusion,
            "absent" => MotionKind::Absent,
            "fist" => MotionKind::Fist,
            "spread" => MotionKind::Spread,
            _ => return None,
        })
    }
}

/// Settings of a synthetic sequence.
#[derive(Debug, Clone, PartialEq)]
pub struct SynthParams {
    /// The text typed (letters, digits, `,./;` and space).
    pub text: String,
    /// Seed of everything random.
    pub seed: u64,
    /// Sensor noise level 0, 1 or 2.
    pub noise: u8,
    /// Size of the generating hand relative to the default 189 × 84 mm.
    pub hand_scale: f64,
    /// The motion.
    pub kind: MotionKind,
    /// Frames per second.
    pub fps: f64,
    /// The sensor's noise σ at 500 mm (mm), instead of the level's 1.1 mm × level.
    pub sigma_mm: Option<f64>,
    /// Fraction of the hand's pixels (not the forearm's) removed in blobs of 3–9 px radius, 0–0.9.
    pub holes: f64,
    /// The other forearm lies on the desk across the whole image, below the typing hand.
    pub crossing_arm: bool,
    /// Mean speed of the hand's glides between keys (mm/s; the peak is 1.5× that).
    pub glide_mm_s: f64,
    /// The depth camera (default [`PinholeCamera::vga`]); the scene is placed on its optical axis
    /// whatever its size, so another sensor's intrinsics see the same hand at its own resolution.
    pub camera: PinholeCamera,
}

impl Default for SynthParams {
    fn default() -> Self {
        SynthParams {
            text: "hello world".into(),
            seed: 1,
            noise: 1,
            hand_scale: 1.0,
            kind: MotionKind::Typing,
            fps: 30.0,
            sigma_mm: None,
            holes: 0.0,
            crossing_arm: false,
            glide_mm_s: 600.0,
            camera: PinholeCamera::vga(),
        }
    }
}

/// A planned sequence: scene, per-frame true poses and the true key presses; frames render on demand.
pub struct Synth {
    /// The camera.
    pub camera: PinholeCamera,
    /// Frames per second.
    pub fps: f64,
    /// The keyboard on the desk.
    pub keyboard: Keyboard,
    /// The desk.
    pub desk: Plane,
    /// The generating hand's shape (perturbed).
    pub shape: HandShape,
    /// The generating hand.
    pub hand: HandModel,
    /// The true pose per frame.
    pub poses: Vec<HandPose>,
    /// The true key presses.
    pub events: Vec<KeyEvent>,
    noise: u8,
    sigma_mm: f64,
    holes: f64,
    crossing_arm: bool,
    seed: u64,
}

fn smoothstep(t: f64) -> f64 {
    let t = t.clamp(0.0, 1.0);
    t * t * (3.0 - 2.0 * t)
}

/// The flexion DoFs a press drives, with their share of the press amount.
/// How far a finger that is not pressing stays above the desk at least (mm).
const CLEARANCE_MM: f64 = 3.0;

fn press_dofs(finger: Finger) -> [(Dof, f64); 3] {
    match finger {
        Finger::Thumb => [(Dof::ThumbMcpFlexion, 0.6), (Dof::ThumbIpFlexion, 0.5), (Dof::ThumbTmAbduction, 0.3)],
        f => {
            let d = f.first_dof();
            let dof = |i| Dof::from_index(d + i).unwrap_or(Dof::WristTx);
            [(dof(2), 0.6), (dof(3), 0.35), (dof(4), 0.15)]
        }
    }
}

impl Synth {
    /// Plans a sequence. Errors: a character not on the keyboard, a hand scale outside 0.5–2, an unknown
    /// noise level.
    pub fn new(params: &SynthParams) -> Result<Synth, String> {
        if !(params.hand_scale.is_finite() && (0.5..=2.0).contains(&params.hand_scale)) {
            return Err(format!("hand scale must be between 0.5 and 2, got {}", params.hand_scale));
        }
        if params.noise > 2 {
            return Err(format!("noise level must be 0, 1 or 2, got {}", params.noise));
        }
        if !(params.fps.is_finite() && (5.0..=240.0).contains(&params.fps)) {
            return Err(format!("fps must be between 5 and 240, got {}", params.fps));
        }
        if let Some(sigma) = params.sigma_mm
            && !(sigma.is_finite() && (0.0..=20.0).contains(&sigma))
        {
            return Err(format!("noise σ must be between 0 and 20 mm, got {sigma}"));
        }
        if !(params.holes.is_finite() && (0.0..=0.9).contains(&params.holes)) {
            return Err(format!(
                "the fraction of hand pixels in holes must be between 0 and 0.9, got {}",
                params.holes
            ));
        }
        if !(params.glide_mm_s.is_finite() && (50.0..=5000.0).contains(&params.glide_mm_s)) {
            return Err(format!("the glide speed must be between 50 and 5000 mm/s, got {}", params.glide_mm_s));
        }
        let text = params.text.to_lowercase();
        if let Some(c) = text.chars().find(|c| finger_for_key(*c).is_none()) {
            return Err(format!("the text holds {c:?}, which is not a key of the ANSI QWERTY layout"));
        }
        let types =
            !matches!(params.kind, MotionKind::Static | MotionKind::Wave | MotionKind::Fist | MotionKind::Spread);
        if types && text.is_empty() {
            return Err("the text to type is empty".into());
        }
        let camera = params.camera;
        PinholeCamera::new(camera.width, camera.height, camera.fx, camera.fy, camera.cx, camera.cy)
            .map_err(|e| format!("the camera: {e}"))?;
        if camera.width < 64 || camera.height < 48 || camera.width * camera.height > 16_000_000 {
            return Err(format!("the camera's image must be 64×48 to 16 Mpx, got {}×{}", camera.width, camera.height));
        }
        let mut rng = Rng::new(params.seed);
        let tilt = rng.range(15.0, 25.0).to_radians();
        let distance = rng.range(450.0, 550.0);
        let up = DVec3::new(0.0, -tilt.sin(), -tilt.cos());
        let centre = DVec3::new(0.0, 0.0, distance);
        let desk = Plane::through(centre, up);
        let row = DVec3::X;
        let col = DVec3::new(0.0, tilt.cos(), -tilt.sin());
        let pitch = 19.05;
        let kb_centre = centre - col * 40.0 + row * rng.range(-10.0, 10.0);
        let keyboard = Keyboard::new(pitch, kb_centre - (row * 4.75 + col * 1.0) * pitch, row, col)?;

        let shape = perturbed_shape(params.hand_scale, &mut rng).map_err(|e| e.to_string())?;
        let hand = perturbed_model(&shape, &mut rng).map_err(|e| e.to_string())?;
        let rotation = DMat3::from_cols(-col, row, -up);
        let limits = JointLimits::default();
        // the metacarpals' rest rotations, from a stream of their own (the rest of the sequence stays
        // as it was without them)
        let mut twist_rng = Rng::new(params.seed ^ 0x0074_7769_7374);
        let twists = [Dof::IndexCmcTwist, Dof::MiddleCmcTwist, Dof::RingCmcTwist, Dof::LittleCmcTwist]
            .map(|d| 0.5 * twist_rng.range(limits.lower[d.index()], limits.upper[d.index()]));
        let mut planner =
            Planner { hand: &hand, limits: &limits, rotation, keyboard, up, rng, twists, poses: Vec::new() };
        let events = planner.plan(&text, params)?;
        let poses = planner.poses;
        Ok(Synth {
            camera,
            fps: params.fps,
            keyboard,
            desk,
            shape,
            hand,
            poses,
            events,
            noise: params.noise,
            sigma_mm: params.sigma_mm.unwrap_or(1.1 * params.noise as f64),
            holes: params.holes,
            crossing_arm: params.crossing_arm,
            seed: params.seed,
        })
    }

    /// Number of frames.
    pub fn len(&self) -> usize {
        self.poses.len()
    }

    /// Whether there are no frames.
    pub fn is_empty(&self) -> bool {
        self.poses.is_empty()
    }

    /// The true forward kinematics of frame `i`.
    pub fn frames(&self, i: usize) -> HandFrames {
        self.hand.kinematics.forward(&self.poses[i])
    }

    /// Renders frame `i`: the noise-free z-depth (f32 mm) and labels into `clean`, and returns the
    /// sensor's u16 depth.
    pub fn render_frame(&self, i: usize, clean: &mut DepthImage) -> Vec<u16> {
        let scene = self.scene(i);
        render_into(&scene, &self.camera, true, clean);
        let mut rng = Rng::new(self.seed.wrapping_mul(0x1000_0000_01b3).wrapping_add(i as u64 + 1));
        let mut depth = sensor_noise_sigma(clean, &self.camera, self.noise, self.sigma_mm, &mut rng);
        if self.holes > 0.0 {
            // the hand's own pixels: where the hand alone (no forearms) is what the camera sees
            let mut hand_only = DepthImage::default();
            let frames = self.frames(i);
            let skinned = self.hand.skin.skin(&frames);
            let scene = Scene::default().with_skin(&self.hand.skin, &skinned).unwrap_or_default();
            render_into(&scene, &self.camera, true, &mut hand_only);
            let hand: Vec<bool> =
                hand_only.depth.iter().zip(&clean.depth).map(|(h, c)| *h > 0.0 && (*h - *c).abs() < 0.5).collect();
            remove_blobs(&mut depth, &hand, self.camera.width, self.holes, &mut rng);
        }
        depth
    }

    /// Frame `i`'s scene: the generating hand's skin, its forearm, the other forearm when it crosses
    /// the image, the desk.
    fn scene(&self, i: usize) -> Scene {
        let frames = self.frames(i);
        let skinned = self.hand.skin.skin(&frames);
        let mut arms = vec![forearm(&self.shape, &frames)];
        if self.crossing_arm {
            arms.push(self.crossing_forearm());
        }
        Scene::default()
            .with_skin(&self.hand.skin, &skinned)
            .unwrap_or_default()
            .with_ellipsoids(PosedEllipsoids { items: arms })
            .with_plane(self.desk)
    }

    /// The other (left) forearm resting on the desk along the keyboard's rows, 110 mm toward the typist
    /// from the keyboard's centre, long enough to cross the whole image.
    fn crossing_forearm(&self) -> PosedEllipsoid {
        let k = &self.keyboard;
        let up = -k.normal();
        let up = if up.z < 0.0 { up } else { -up };
        let centre = k.origin + k.row_dir * (4.75 * k.pitch_mm) + k.col_dir * (1.0 * k.pitch_mm + 110.0);
        let radii = DVec3::new(420.0, 34.0, 28.0);
        let spec = EllipsoidSpec { segment: Segment::Palm, center: DVec3::ZERO, radii };
        let axes = DMat3::from_cols(k.row_dir, k.col_dir, -up);
        let camera_from_unit =
            glam::DAffine3 { matrix3: axes * DMat3::from_diagonal(radii), translation: centre + up * (radii.z - 2.0) };
        PosedEllipsoid { spec, camera_from_unit, unit_from_camera: camera_from_unit.inverse() }
    }

    /// The projector–camera rig of the stripes path: the sequence's camera, a 1024×768 projector
    /// 120 mm to its right turned toward the desk, 67 stripes of 14 px (5 colours, window 4): about
    /// 6 camera pixels per stripe, which the decoder needs on the hand's slopes (8-px stripes, 3 camera
    /// pixels, lost most of the hand to blur).
    pub fn rig(&self) -> Result<mlfm_ranging::Rig, String> {
        let c = &self.camera;
        let text = format!(
            r#"{{"camera": {{"width": {}, "height": {}, "fx": {}, "fy": {}, "cx": {}, "cy": {}}},
                "projector": {{"width": 1024, "height": 768, "fx": 1400, "fy": 1400, "cx": 511.5, "cy": 383.5}},
                "projector_from_camera": {{"rotation_vector": [0, 0.2, 0], "translation_mm": [-120, 0, 10]}},
                "pattern": {{"orientation": "vertical", "stripe_width_px": 14, "offset_px": 43,
                            "de_bruijn": {{"colors": 5, "window": 4}}}}}}"#,
            c.width, c.height, c.fx, c.fy, c.cx, c.cy
        );
        mlfm_ranging::Rig::parse_json(&text)
    }

    /// Frame `i` through the stripes path: the simulated colour capture and the depth decoded from it
    /// with Zhang et al.'s multi-pass dynamic programming (`mlfm range --identity multi-pass-dp`):
    /// slower than the default window votes, but the time here goes to the simulation, and the
    /// tracker follows it better (docs/RANGING.md).
    pub fn capture_frame(&self, i: usize, rig: &mlfm_ranging::Rig) -> (Vec<[u8; 3]>, Vec<u16>) {
        let scene = self.scene(i);
        let params = mlfm_ranging::CaptureParams { seed: self.seed.wrapping_add(i as u64), ..Default::default() };
        let capture = mlfm_ranging::simulate(rig, &scene, &params);
        let decode = mlfm_ranging::DecodeParams { identity: mlfm_ranging::Identity::MultiPassDp, ..Default::default() };
        let depth = match mlfm_ranging::decode(rig, &capture.rgb, &decode) {
            Ok(d) => d.depth.iter().map(|z| z.round().clamp(0.0, 65535.0) as u16).collect(),
            Err(_) => vec![0; capture.rgb.len()],
        };
        (capture.rgb, depth)
    }
}

/// A simulated colour capture and the depth decoded from it ([`Synth::capture_frame`]).
type Capture = (Vec<[u8; 3]>, Vec<u16>);

/// A rig as rig-format.md's JSON.
fn rig_json(rig: &mlfm_ranging::Rig) -> String {
    let device = |d: &mlfm_ranging::Device| {
        serde_json::json!({"width": d.width, "height": d.height, "fx": d.fx, "fy": d.fy, "cx": d.cx, "cy": d.cy,
            "skew": d.skew, "distortion": d.distortion})
    };
    let r = mlfm_kinematics::so3::log(rig.projector_from_camera.matrix3);
    let colors: Vec<String> =
        rig.pattern.colors.iter().map(|c| format!("#{:02X}{:02X}{:02X}", c[0], c[1], c[2])).collect();
    serde_json::json!({
        "camera": device(&rig.camera),
        "projector": device(&rig.projector),
        "projector_from_camera": {"rotation_vector": r.to_array(), "translation_mm": rig.projector_from_camera.translation.to_array()},
        "pattern": {"orientation": "vertical", "stripe_width_px": rig.pattern.stripe_width_px,
            "offset_px": rig.pattern.offset_px, "colors": colors, "window": 4},
    })
    .to_string()
}

/// The default shape, scaled and perturbed (see the module documentation).
fn perturbed_shape(scale: f64, rng: &mut Rng) -> Result<HandShape, mlfm_kinematics::Error> {
    let length = 189.0 * scale * rng.range(0.97, 1.03);
    let breadth = 84.0 * scale * rng.range(0.97, 1.03);
    let mut shape = HandShape::from_dimensions(Side::Right, length, breadth)?;
    for finger in Finger::ALL {
        for bone in [Bone::Metacarpal, Bone::Proximal, Bone::Middle, Bone::Distal] {
            if let Some(l) = shape.bone_length(finger, bone) {
                shape.set_bone_length(finger, bone, l * rng.range(0.94, 1.06))?;
            }
        }
    }
    Ok(shape)
}

/// A hand whose ellipsoids (and so its blended skin) are perturbed too.
fn perturbed_model(shape: &HandShape, rng: &mut Rng) -> Result<HandModel, mlfm_models::Error> {
    let kinematics = mlfm_kinematics::HandKinematics::new(shape)?;
    let mut ellipsoids = EllipsoidModel::new(shape);
    for e in &mut ellipsoids.ellipsoids {
        e.radii *= DVec3::new(rng.range(0.95, 1.05), rng.range(0.92, 1.08), rng.range(0.92, 1.08));
    }
    let skin = SkinModel::new(&kinematics, &ellipsoids)?;
    Ok(HandModel { kinematics, ellipsoids, skin })
}

/// The forearm: an elongated ellipsoid behind the wrist, in the wrist frame.
fn forearm(shape: &HandShape, frames: &HandFrames) -> PosedEllipsoid {
    let b = shape.hand_breadth_mm;
    let spec = EllipsoidSpec {
        segment: Segment::Palm,
        center: DVec3::new(-150.0, 0.0, 0.05 * b),
        radii: DVec3::new(165.0, 0.36 * b, 0.28 * b),
    };
    let camera_from_unit = frames.camera_from_wrist * spec.segment_from_unit();
    PosedEllipsoid { spec, camera_from_unit, unit_from_camera: camera_from_unit.inverse() }
}

struct Planner<'a> {
    hand: &'a HandModel,
    limits: &'a JointLimits,
    rotation: DMat3,
    keyboard: Keyboard,
    up: DVec3,
    rng: Rng,
    /// CMC twists of index, middle, ring and little (rad), the same in every posture
    twists: [f64; 4],
    poses: Vec<HandPose>,
}

impl Planner<'_> {
    fn height(&self, p: DVec3) -> f64 {
        self.keyboard.height(p)
    }

    /// The hover posture (fingers curled), translation 0, with a small seeded variation.
    fn posture(&mut self) -> HandPose {
        let mut p = HandPose::default();
        p.set_rotation_vector(mlfm_kinematics::so3::log(self.rotation));
        for (k, f) in [Finger::Index, Finger::Middle, Finger::Ring, Finger::Little].into_iter().enumerate() {
            let d = f.first_dof();
            p.0[d] = self.twists[k];
            p.0[d + 2] = 0.30 + self.rng.range(-0.04, 0.04);
            p.0[d + 3] = 0.55 + self.rng.range(-0.05, 0.05);
            p.0[d + 4] = 0.30 + self.rng.range(-0.05, 0.05);
        }
        p[Dof::ThumbMcpFlexion] = 0.25;
        p[Dof::ThumbIpFlexion] = 0.2;
        self.limits.clamp(&p)
    }

    fn with_translation(&self, pose: &HandPose, t: DVec3) -> HandPose {
        let mut p = *pose;
        p.set_translation(t);
        p
    }

    /// Places the hand at `target` on the desk (its index fingertip above it) at hover height.
    fn hover_at(&self, posture: &HandPose, anchor: DVec3) -> HandPose {
        let f = self.hand.kinematics.forward(posture);
        let lowest = Finger::ALL[1..].iter().map(|g| self.height(f.fingertip(*g))).fold(f64::INFINITY, f64::min);
        let tip = f.fingertip(Finger::Index);
        // move in the plane so the index tip is over `anchor`, then to hover height
        let d = anchor - tip;
        let lateral = d - self.up * d.dot(self.up);
        self.with_translation(posture, posture.translation() + lateral + self.up * (12.0 - lowest))
    }

    /// A posture with finger `finger` pressed by `amount` and neighbours by a quarter of it.
    fn pressed(&self, base: &HandPose, finger: Finger, amount: f64) -> HandPose {
        let mut p = *base;
        for (dof, share) in press_dofs(finger) {
            p[dof] += share * amount;
        }
        if finger != Finger::Thumb {
            for n in [finger.index() - 1, finger.index() + 1] {
                if (1..=4).contains(&n) && n != finger.index() {
                    for (dof, share) in press_dofs(Finger::ALL[n]) {
                        p[dof] += 0.25 * share * amount;
                    }
                }
            }
        }
        self.limits.clamp(&p)
    }

    /// Press amount and extra wrist lowering for `finger`'s tip to touch the desk. The tip's height
    /// is not monotonic in the amount (a finger curled past vertical swings its tip back up): the
    /// first amount that reaches the desk, scanning up from 0 and then bisecting; when none does, the
    /// amount of the lowest tip and the wrist lowered by the rest.
    fn contact(&self, base: &HandPose, finger: Finger) -> (f64, f64) {
        let tip_height =
            |a: f64| self.height(self.hand.kinematics.forward(&self.pressed(base, finger, a)).fingertip(finger));
        let (step, max) = (0.05, 1.6);
        let (mut lowest, mut lowest_at) = (tip_height(0.0), 0.0);
        let mut a = 0.0;
        while a < max {
            let next = a + step;
            let h = tip_height(next);
            if h <= 0.0 {
                let (mut lo, mut hi) = (a, next);
                for _ in 0..30 {
                    let mid = 0.5 * (lo + hi);
                    if tip_height(mid) > 0.0 { lo = mid } else { hi = mid }
                }
                return (hi, 0.0);
            }
            if h < lowest {
                (lowest, lowest_at) = (h, next);
            }
            a = next;
        }
        (lowest_at, lowest)
    }

    /// The pose with `finger` pressed by the fraction `s` of its contact, the contact point over `key`.
    fn key_pose(&self, base: &HandPose, finger: Finger, key: DVec3, s: f64, contact: (f64, f64)) -> HandPose {
        let mut p = self.pressed(base, finger, contact.0 * s);
        let mut t = p.translation() - self.up * contact.1 * s;
        p.set_translation(t);
        // keep the finger's (pressed) tip over the key
        let full = {
            let mut q = self.pressed(base, finger, contact.0);
            q.set_translation(base.translation() - self.up * contact.1);
            self.hand.kinematics.forward(&q).fingertip(finger)
        };
        let d = key - full;
        t += d - self.up * d.dot(self.up);
        p.set_translation(t);
        self.off_the_desk(p, finger)
    }

    /// `pose` with every finger but `pressing` that would reach into the desk (a neighbour flexed in
    /// sympathy while the hand lowers for a short finger's press) extended until its tip clears the
    /// desk by [`CLEARANCE_MM`]: the first extension that does, scanning up from none and then
    /// bisecting; when none does, the one of the highest tip.
    fn off_the_desk(&self, pose: HandPose, pressing: Finger) -> HandPose {
        let mut pose = pose;
        for g in Finger::ALL {
            if g == pressing {
                continue;
            }
            let extended = |e: f64| {
                let mut q = pose;
                for (dof, share) in press_dofs(g) {
                    q[dof] -= share * e;
                }
                self.limits.clamp(&q)
            };
            let height = |q: &HandPose| self.height(self.hand.kinematics.forward(q).fingertip(g));
            if height(&pose) >= CLEARANCE_MM {
                continue;
            }
            let (step, max) = (0.05, 1.6);
            let (mut best, mut best_height) = (pose, height(&pose));
            let mut e = 0.0;
            while e < max {
                let next = e + step;
                let q = extended(next);
                let h = height(&q);
                if h >= CLEARANCE_MM {
                    let (mut lo, mut hi) = (e, next);
                    for _ in 0..20 {
                        let mid = 0.5 * (lo + hi);
                        if height(&extended(mid)) >= CLEARANCE_MM { hi = mid } else { lo = mid }
                    }
                    best = extended(hi);
                    break;
                }
                if h > best_height {
                    (best, best_height) = (q, h);
                }
                e = next;
            }
            pose = best;
        }
        pose
    }

    fn tremor(&mut self, p: &HandPose, frame: usize) -> HandPose {
        let mut q = *p;
        let w = frame as f64 * 0.37;
        q.set_translation(p.translation() + DVec3::new(w.sin(), (1.3 * w).cos(), (0.7 * w).sin() * 0.5));
        q
    }

    fn plan(&mut self, text: &str, params: &SynthParams) -> Result<Vec<KeyEvent>, String> {
        let fps = params.fps;
        let home = self.keyboard.key_center('j').ok_or("no key j")?;
        let base = self.posture();
        let rest = self.hover_at(&base, home);
        let mut events = Vec::new();
        // the hand enters settled: a few still frames to start on
        let lead = (0.4 * fps).round() as usize;
        for _ in 0..lead {
            let frame = self.poses.len();
            let p = self.tremor(&rest, frame);
            self.poses.push(p);
        }
        match params.kind {
            MotionKind::Static => {
                let n = ((text.chars().count() as f64 * 0.22 + 1.0) * fps).round() as usize;
                for _ in 0..n {
                    let frame = self.poses.len();
                    let p = self.tremor(&rest, frame);
                    self.poses.push(p);
                }
            }
            MotionKind::Wave => self.wave(&rest, (3.0 * fps) as usize),
            MotionKind::Fist => self.fist(&rest, (3.0 * fps) as usize),
            MotionKind::Spread => self.spread(&rest, (4.0 * fps) as usize),
            MotionKind::Typing | MotionKind::Occlusion | MotionKind::Absent => {
                let mut current = rest;
                let chars: Vec<char> = text.chars().collect();
                if params.kind == MotionKind::Absent {
                    // the empty desk first: the hand far outside the view
                    let away = self.gone(&rest);
                    self.poses.splice(0..0, std::iter::repeat_n(away, fps as usize));
                }
                for (k, c) in chars.iter().enumerate() {
                    if params.kind == MotionKind::Occlusion && k == chars.len() / 2 {
                        self.leave(&current, (0.5 * fps) as usize);
                    }
                    if params.kind == MotionKind::Absent && k == chars.len() / 2 {
                        let away = self.gone(&current);
                        self.poses.extend(std::iter::repeat_n(away, fps as usize));
                    }
                    let finger = finger_for_key(*c).ok_or("key")?;
                    let key = self.keyboard.key_center(*c).ok_or("key")?;
                    let mut posture = self.posture();
                    // hover posture with this finger's tip over the key (the index anchors the hand)
                    let f = self.hand.kinematics.forward(&self.hover_at(&posture, home));
                    let offset = f.fingertip(finger) - f.fingertip(Finger::Index);
                    posture = self.hover_at(&posture, key - offset);
                    let contact = self.contact(&posture, finger);
                    let duration = self.rng.range(0.15, 0.30);
                    let n = ((duration * fps).round() as usize).max(5);
                    let down = (0.45 * n as f64).ceil() as usize;
                    let hold = ((0.15 * n as f64).round() as usize).max(1);
                    let up = n.saturating_sub(down + hold).max(1);
                    // a long way to the next key takes longer: the hand glides there first at the
                    // glide speed (the press itself moves it the last bit)
                    let hover = self.key_pose(&posture, finger, key, 0.0, contact);
                    let distance = (hover.translation() - current.translation()).length();
                    let glide = ((distance / (params.glide_mm_s / fps)).ceil() as usize).saturating_sub(down);
                    for i in 0..glide {
                        let m = smoothstep((i + 1) as f64 / (glide + 1) as f64);
                        self.poses.push(blend(&current, &hover, m));
                    }
                    let start_pose = *self.poses.last().unwrap_or(&current);
                    let first = self.poses.len();
                    for i in 0..down {
                        let s = smoothstep((i + 1) as f64 / down as f64);
                        let m = smoothstep((i + 1) as f64 / (down.max(2) - 1) as f64);
                        let target = self.key_pose(&posture, finger, key, s, contact);
                        self.poses.push(blend(&start_pose, &target, m));
                    }
                    for _ in 0..hold {
                        self.poses.push(self.key_pose(&posture, finger, key, 1.0, contact));
                    }
                    for i in 0..up {
                        let s = 1.0 - smoothstep((i + 1) as f64 / up as f64);
                        self.poses.push(self.key_pose(&posture, finger, key, s, contact));
                    }
                    current = *self.poses.last().unwrap_or(&posture);
                    // the event: the first frame whose fingertip touches the desk (within 0.5 mm)
                    let touch = (first..self.poses.len())
                        .find(|i| self.height(self.hand.kinematics.forward(&self.poses[*i]).fingertip(finger)) <= 0.5);
                    if let Some(frame) = touch {
                        events.push(KeyEvent { frame, t: frame as f64 / fps, key: *c, finger, hand: "right".into() });
                    }
                }
            }
        }
        let tail = (0.3 * fps).round() as usize;
        let last = *self.poses.last().unwrap_or(&rest);
        for _ in 0..tail {
            self.poses.push(last);
        }
        if params.kind == MotionKind::Absent {
            let away = self.gone(&last);
            self.poses.extend(std::iter::repeat_n(away, (0.5 * fps) as usize));
        }
        Ok(events)
    }

    /// `from` moved a metre along the rows: far outside the view.
    fn gone(&self, from: &HandPose) -> HandPose {
        let mut p = *from;
        p.set_translation(from.translation() + self.keyboard.row_dir * 1000.0);
        p
    }

    /// A fist drifting slowly over the keys: every finger curled to its limits, the thumb over them.
    fn fist(&mut self, rest: &HandPose, frames: usize) {
        /// Least height of the curling hand's skin over the desk (mm).
        const FIST_CLEARANCE_MM: f64 = 10.0;
        let mut fist = *rest;
        for f in [Finger::Index, Finger::Middle, Finger::Ring, Finger::Little] {
            let d = f.first_dof();
            fist.0[d + 2] = 1.5;
            fist.0[d + 3] = 1.7;
            fist.0[d + 4] = 1.2;
        }
        fist[Dof::ThumbMcpFlexion] = 0.8;
        fist[Dof::ThumbIpFlexion] = 0.9;
        let fist = self.limits.clamp(&fist);
        // the curled fingers sit higher over the desk: lower the hand to hover as low as before
        let frames_now = self.hand.kinematics.forward(&fist);
        let lowest = Finger::ALL.iter().map(|g| self.height(frames_now.fingertip(*g))).fold(f64::INFINITY, f64::min);
        let base = fist.translation() - self.up * (lowest - 25.0).max(0.0);
        let n = frames.max(2);
        for i in 0..n {
            let t = i as f64 / n as f64 * std::f64::consts::TAU;
            let mut p = blend(rest, &fist, smoothstep(i as f64 / (0.2 * n as f64)));
            let drift = self.keyboard.row_dir * 50.0 * t.sin() + self.keyboard.col_dir * 20.0 * (2.0 * t).sin();
            let along = smoothstep(i as f64 / (0.2 * n as f64));
            p.set_translation(rest.translation() + (base - rest.translation()) * along + drift);
            let mut p = self.tremor(&p, i);
            // fingers curling from the hover sweep their tips and knuckles down: the hand lifts so that
            // its skin stays `FIST_CLEARANCE_MM` over the desk (the truth has no press here, so no
            // finger may touch: a tip brushing the desk is a contact a keyboard rightly reports)
            let skinned = self.hand.skin.skin(&self.hand.kinematics.forward(&p));
            let lowest = skinned.vertices.iter().map(|v| self.height(*v)).fold(f64::INFINITY, f64::min);
            if lowest < FIST_CLEARANCE_MM {
                p.set_translation(p.translation() - self.up * (lowest - FIST_CLEARANCE_MM));
            }
            self.poses.push(p);
        }
    }

    /// The hand slides out of the image along the row and back.
    fn leave(&mut self, from: &HandPose, frames: usize) {
        let away = self.keyboard.row_dir * 420.0 - self.up * -60.0;
        for i in 0..frames {
            let s = (std::f64::consts::PI * (i + 1) as f64 / frames as f64).sin();
            let mut p = *from;
            p.set_translation(from.translation() + away * smoothstep(s * 1.6));
            self.poses.push(p);
        }
    }

    fn spread(&mut self, rest: &HandPose, frames: usize) {
        // the hand's long axis (toward the fingers) in the camera frame
        let long = self.rotation * DVec3::X;
        let mut flat = *rest;
        for (k, f) in [Finger::Index, Finger::Middle, Finger::Ring, Finger::Little].iter().enumerate() {
            let d = f.first_dof();
            flat.0[d + 1] = [-0.2, -0.07, 0.07, 0.2][k];
            flat.0[d + 2] = 0.05;
            flat.0[d + 3] = 0.05;
            flat.0[d + 4] = 0.03;
        }
        flat[Dof::ThumbTmAbduction] += 0.3;
        flat[Dof::ThumbMcpFlexion] = 0.05;
        flat[Dof::ThumbIpFlexion] = 0.05;
        let n = frames.max(2);
        for i in 0..n {
            let s = i as f64 / n as f64;
            let t = s * std::f64::consts::TAU;
            // open the hand over the first fifth, then turn it: palm down → palm up → palm down
            let mut p = blend(rest, &flat, smoothstep(s / 0.2));
            let roll = std::f64::consts::FRAC_PI_2 * (1.0 - t.cos());
            p.set_rotation_vector(mlfm_kinematics::so3::log(so3_about(long, roll) * self.rotation));
            p.set_translation(rest.translation() + self.up * 45.0 + self.keyboard.row_dir * 40.0 * t.sin());
            let p = self.tremor(&self.limits.clamp(&p), i);
            self.poses.push(p);
        }
    }

    fn wave(&mut self, rest: &HandPose, frames: usize) {
        for i in 0..frames {
            let t = i as f64 / frames as f64 * std::f64::consts::TAU;
            let mut p = *rest;
            p.set_translation(
                rest.translation() + self.keyboard.row_dir * 60.0 * t.sin() + self.up * 15.0 * (1.0 - t.cos()),
            );
            let yaw = so3_about(self.up, 0.25 * (2.0 * t).sin());
            p.set_rotation_vector(mlfm_kinematics::so3::log(yaw * self.rotation));
            for (k, f) in [Finger::Index, Finger::Middle, Finger::Ring, Finger::Little].iter().enumerate() {
                let d = f.first_dof();
                let phase = (3.0 * t - k as f64 * 0.8).sin();
                p.0[d + 1] = 0.12 * phase * if k < 2 { -1.0 } else { 1.0 };
                p.0[d + 2] = 0.25 + 0.35 * (0.5 + 0.5 * phase);
                p.0[d + 3] = 0.4 + 0.4 * (0.5 + 0.5 * phase);
            }
            p[Dof::ThumbTmAbduction] += 0.3 * t.sin();
            let p = self.limits.clamp(&p);
            self.poses.push(p);
        }
    }
}

fn so3_about(axis: DVec3, angle: f64) -> DMat3 {
    DMat3::from_axis_angle(axis.normalize(), angle)
}

/// Linear blend of two poses (rotation vectors blended linearly: the poses here are close).
fn blend(a: &HandPose, b: &HandPose, t: f64) -> HandPose {
    let mut p = *a;
    for i in 0..p.0.len() {
        p.0[i] = a.0[i] + (b.0[i] - a.0[i]) * t;
    }
    p
}

/// The depth sensor (see the module documentation): clean f32 depth to noisy u16 millimetres.
pub fn sensor_noise(clean: &DepthImage, camera: &PinholeCamera, level: u8, rng: &mut Rng) -> Vec<u16> {
    sensor_noise_sigma(clean, camera, level, 1.1 * level as f64, rng)
}

/// Removes blobs (discs of 3–9 px radius centred on `hand` pixels) from `depth` until `fraction` of the
/// `hand` pixels are gone.
fn remove_blobs(depth: &mut [u16], hand: &[bool], width: usize, fraction: f64, rng: &mut Rng) {
    let pixels: Vec<usize> = (0..hand.len()).filter(|i| hand[*i]).collect();
    if pixels.is_empty() || width == 0 {
        return;
    }
    let height = hand.len() / width;
    let goal = (fraction * pixels.len() as f64).round() as usize;
    let mut removed = pixels.iter().filter(|i| depth[**i] == 0).count();
    for _ in 0..10_000 {
        if removed >= goal {
            break;
        }
        let c = pixels[((rng.uniform() * pixels.len() as f64) as usize).min(pixels.len() - 1)];
        let (cx, cy, r) = ((c % width) as f64, (c / width) as f64, rng.range(3.0, 9.0));
        for y in (cy - r).max(0.0) as usize..((cy + r) as usize + 1).min(height) {
            for x in (cx - r).max(0.0) as usize..((cx + r) as usize + 1).min(width) {
                let i = y * width + x;
                if (x as f64 - cx).hypot(y as f64 - cy) <= r && hand[i] && depth[i] != 0 {
                    depth[i] = 0;
                    removed += 1;
                }
            }
        }
    }
}

/// [`sensor_noise`] with the Gaussian σ at 500 mm given (mm) instead of the level's; the level still
/// sets the dropouts, flying pixels and holes (level 0 with σ > 0: noise only).
pub fn sensor_noise_sigma(
    clean: &DepthImage,
    camera: &PinholeCamera,
    level: u8,
    sigma_mm: f64,
    rng: &mut Rng,
) -> Vec<u16> {
    let (w, h) = (clean.width, clean.height);
    let z = &clean.depth;
    let quantise = |v: f64| v.round().clamp(0.0, 65535.0) as u16;
    if level == 0 && sigma_mm <= 0.0 {
        return z.iter().map(|v| quantise(*v as f64)).collect();
    }
    let k = level as f64;
    let mut out = vec![0u16; w * h];
    for y in 0..h {
        for x in 0..w {
            let i = y * w + x;
            let zi = z[i] as f64;
            if zi <= 0.0 {
                continue;
            }
            // the largest step to a 4-neighbour, and the surface's slant from depth gradients
            let at = |xx: usize, yy: usize| z[yy * w + xx] as f64;
            let (xl, xr, yu, yd) = (x.saturating_sub(1), (x + 1).min(w - 1), y.saturating_sub(1), (y + 1).min(h - 1));
            let neighbours = [at(xl, y), at(xr, y), at(x, yu), at(x, yd)];
            let (mut step, mut other) = (0.0f64, zi);
            for n in neighbours {
                let d = if n > 0.0 { (n - zi).abs() } else { 0.0 };
                if d > step {
                    step = d;
                    other = n;
                }
            }
            let edge = step > 10.0;
            let grazing = if edge {
                false
            } else {
                let p = camera.unproject(x as f64, y as f64, zi);
                let px =
                    camera.unproject(xr as f64, y as f64, at(xr, y)) - camera.unproject(xl as f64, y as f64, at(xl, y));
                let py =
                    camera.unproject(x as f64, yd as f64, at(x, yd)) - camera.unproject(x as f64, yu as f64, at(x, yu));
                let n = px.cross(py).normalize_or_zero();
                n.dot(p.normalize()).abs() < 75f64.to_radians().cos()
            };
            if (edge && rng.uniform() < 0.4 * k) || (grazing && rng.uniform() < (0.6 * k).min(0.95)) {
                continue;
            }
            let mut v = zi;
            if edge && rng.uniform() < 0.1 * k {
                v = zi + (other - zi) * rng.range(0.2, 0.8);
            }
            let sigma = sigma_mm * (zi / 500.0).powi(2);
            out[i] = quantise(v * 1.001 + sigma * rng.normal());
        }
    }
    // holes
    let holes = (3.0 * k) as usize;
    for _ in 0..holes {
        let (cx, cy, r) = (rng.range(0.0, w as f64), rng.range(0.0, h as f64), rng.range(2.0, 4.0));
        for y in (cy - r).max(0.0) as usize..((cy + r) as usize + 1).min(h) {
            for x in (cx - r).max(0.0) as usize..((cx + r) as usize + 1).min(w) {
                if (x as f64 - cx).hypot(y as f64 - cy) <= r {
                    out[y * w + x] = 0;
                }
            }
        }
    }
    out
}

impl Synth {
    /// The ground-truth line of frame `i` (groundtruth.jsonl), with the true pose as an extension.
    pub fn groundtruth_json(&self, i: usize) -> String {
        let frames = self.frames(i);
        let joints: serde_json::Map<String, serde_json::Value> =
            frames.named_joints().iter().map(|(k, p)| (k.to_string(), serde_json::json!(round3(*p)))).collect();
        serde_json::json!({
            "frame": i,
            "t": (i as f64 / self.fps * 1e4).round() / 1e4,
            "hand": "right",
            "fingertips_mm": fingertips_json(&frames.fingertips),
            "joints_mm": joints,
            "pose": self.poses[i].0.iter().map(|x| (x * 1e6).round() / 1e6).collect::<Vec<_>>(),
        })
        .to_string()
    }

    /// Writes the whole sequence into `dir` (created): camera.json, keyboard.json, depth/NNNNNN.png,
    /// groundtruth.jsonl, events.jsonl and synth.json (the generating hand's shape). `progress` is
    /// called after each frame.
    pub fn write(&self, dir: &Path, progress: impl FnMut(usize, usize)) -> anyhow::Result<()> {
        self.write_as(dir, false, progress)
    }

    /// [`Synth::write`], with `stripes`: every frame through the colour-stripe path — the simulated
    /// capture kept as color/NNNNNN.png, rig.json written, depth/ decoded from the captures.
    pub fn write_as(&self, dir: &Path, stripes: bool, mut progress: impl FnMut(usize, usize)) -> anyhow::Result<()> {
        use anyhow::Context;
        let depth_dir = dir.join("depth");
        std::fs::create_dir_all(&depth_dir).with_context(|| format!("{}: cannot create", depth_dir.display()))?;
        let write = |name: &str, text: String| {
            let path = dir.join(name);
            std::fs::write(&path, text + "\n").with_context(|| format!("{}: cannot write", path.display()))
        };
        write("camera.json", camera_json(&self.camera, self.fps))?;
        write("keyboard.json", self.keyboard.to_json())?;
        write(
            "synth.json",
            serde_json::json!({
                "generator": "mlfm-tracker synth (perturbed hand, forearm, sensor noise)",
                "hand_length_mm": self.shape.hand_length_mm,
                "hand_breadth_mm": self.shape.hand_breadth_mm,
                "shape": self.shape,
                "noise": self.noise,
                "seed": self.seed,
                "text": self.events.iter().map(|e| e.key).collect::<String>(),
            })
            .to_string(),
        )?;
        let mut clean = DepthImage::default();
        let rig = if stripes { Some(self.rig().map_err(anyhow::Error::msg)?) } else { None };
        if let Some(r) = &rig {
            std::fs::create_dir_all(dir.join("color"))
                .with_context(|| format!("{}: cannot create", dir.join("color").display()))?;
            write("rig.json", rig_json(r))?;
        }
        // the captures of a few frames at a time on rayon's threads (each frame's capture depends on
        // its number alone, so the files are the same with any number of threads)
        let frames: Vec<usize> = (0..self.len()).collect();
        for chunk in frames.chunks(if rig.is_some() { 8 } else { 1 }) {
            let captures: Vec<Option<Capture>> = match &rig {
                Some(r) => {
                    use rayon::prelude::*;
                    chunk.par_iter().map(|&i| Some(self.capture_frame(i, r))).collect()
                }
                None => vec![None; chunk.len()],
            };
            for (&i, capture) in chunk.iter().zip(captures) {
                let depth = match capture {
                    Some((rgb, depth)) => {
                        let path = dir.join("color").join(format!("{i:06}.png"));
                        let (w, h) = (self.camera.width as u32, self.camera.height as u32);
                        image::RgbImage::from_fn(w, h, |x, y| image::Rgb(rgb[(y * w + x) as usize]))
                            .save(&path)
                            .with_context(|| format!("{}: cannot write", path.display()))?;
                        depth
                    }
                    None => self.render_frame(i, &mut clean),
                };
                write_depth_png(&depth_path(dir, i), &depth, self.camera.width, self.camera.height)?;
                progress(i + 1, self.len());
            }
        }
        write_lines(&dir.join("groundtruth.jsonl"), (0..self.len()).map(|i| self.groundtruth_json(i)))?;
        write_lines(&dir.join("events.jsonl"), self.events.iter().map(|e| e.to_json()))?;
        Ok(())
    }
}
