//! Key-press detection on synthetic fingertip trajectories (property tests).
#![allow(clippy::unwrap_used)]

use glam::DVec3;
use mlfm_tracker::DetectorParams;
use mlfm_tracker::keyboard::{KeyDetector, Keyboard, key_cells};
use proptest::prelude::*;

/// A keyboard tilted like the synthetic scenes: 20° about the camera's x axis, 480 mm away.
fn keyboard() -> Keyboard {
    let t = 20f64.to_radians();
    let col = DVec3::new(0.0, t.cos(), -t.sin());
    Keyboard::new(19.05, DVec3::new(-90.0, -20.0, 480.0), DVec3::X, col).unwrap()
}

/// Five fingertips hovering `hover` mm above the plane around `centre`, finger `f` at `height`.
fn tips(kb: &Keyboard, centre: DVec3, f: usize, height: f64, hover: f64) -> [DVec3; 5] {
    std::array::from_fn(|i| {
        let p = centre + kb.row_dir * (i as f64 - f as f64) * 19.05 - kb.col_dir * if i == 0 { -40.0 } else { 0.0 };
        p + kb.normal() * if i == f { height } else { hover }
    })
}

/// Height profile of a tap: hover, down to `bottom` in `down` frames, hold, back up.
fn tap(hover: f64, bottom: f64, down: usize, hold: usize) -> Vec<f64> {
    let mut h = vec![hover; 8];
    h.extend((1..=down).map(|i| hover + (bottom - hover) * i as f64 / down as f64));
    h.extend(std::iter::repeat_n(bottom, hold));
    h.extend((1..=down).map(|i| bottom + (hover - bottom) * i as f64 / down as f64));
    h.extend(vec![hover; 6]);
    h
}

proptest! {
    /// A fingertip that dips to the plane inside a key cell gives exactly one event, for that key.
    #[test]
    fn a_dip_is_one_press(key in 0usize..41, finger in 1usize..5, du in -0.35f64..0.35, dv in -0.35f64..0.35,
                          hover in 12.0f64..30.0, down in 2usize..5, hold in 1usize..4, bottom in -1.0f64..1.5) {
        let kb = keyboard();
        let cell = key_cells()[key];
        let centre = kb.origin + (kb.row_dir * (cell.u + du * cell.width.min(1.0)) + kb.col_dir * (cell.v + dv)) * kb.pitch_mm;
        let mut detector = KeyDetector::new(kb, DetectorParams::default());
        let mut events = Vec::new();
        for (frame, h) in tap(hover, bottom, down, hold).into_iter().enumerate() {
            let t = tips(&kb, centre, finger, h, hover);
            // the other fingers must not be on keys that matter: move them off the layout's plane
            events.extend(detector.push(frame, Some(&t)));
        }
        prop_assert_eq!(events.len(), 1, "events {:?}", events);
        prop_assert_eq!(events[0].key, cell.key);
        prop_assert_eq!(events[0].finger.index(), finger);
    }

    /// A fingertip that comes down to 5 mm above the plane and hovers gives no event.
    #[test]
    fn hovering_is_no_press(key in 0usize..41, finger in 1usize..5, hover in 12.0f64..30.0, down in 2usize..5) {
        let kb = keyboard();
        let cell = key_cells()[key];
        let centre = kb.origin + (kb.row_dir * cell.u + kb.col_dir * cell.v) * kb.pitch_mm;
        let mut detector = KeyDetector::new(kb, DetectorParams::default());
        for (frame, h) in tap(hover, 5.0, down, 10).into_iter().enumerate() {
            prop_assert!(detector.push(frame, Some(&tips(&kb, centre, finger, h, hover))).is_empty());
        }
    }

    /// Arbitrary trajectories (including non-finite values and lost frames) never panic, and a finger
    /// never presses twice within the debounce interval.
    #[test]
    fn arbitrary_trajectories(points in proptest::collection::vec(
        proptest::option::of(proptest::array::uniform5((-1e4f64..1e4, -1e4f64..1e4, -1e4f64..1e4))), 0..60)) {
        let mut detector = KeyDetector::new(keyboard(), DetectorParams::default());
        let mut last = [None::<usize>; 5];
        for (frame, p) in points.iter().enumerate() {
            let tips = p.map(|a| a.map(|(x, y, z)| DVec3::new(x, y, z)));
            for e in detector.push(frame, tips.as_ref()) {
                if let Some(l) = last[e.finger.index()] {
                    prop_assert!(frame >= l + DetectorParams::default().min_interval_frames);
                }
                last[e.finger.index()] = Some(frame);
            }
        }
        let nan = DetectorParams { touch_mm: f64::NAN, ..DetectorParams::default() };
        let mut d = KeyDetector::new(keyboard(), nan);
        prop_assert!(d.push(0, Some(&[DVec3::NAN; 5])).is_empty());
    }
}

proptest! {
    /// A finger whose tracked tip sits `bias` mm above or below the true one: once its first press
    /// bottoms out under the touch height, later presses are found at its own contact level, one
    /// event each, and a finger tracked low does not press early while it is still coming down.
    #[test]
    fn a_biased_finger_learns_its_contact_level(finger in 1usize..5, bias in -6.0f64..4.0, hover in 14.0f64..30.0,
                                                  first in -1.0f64..3.5, down in 2usize..5, hold in 1usize..4) {
        let kb = keyboard();
        let cell = key_cells().into_iter().find(|c| c.key == 'f').unwrap();
        let centre = kb.origin + (kb.row_dir * cell.u + kb.col_dir * cell.v) * kb.pitch_mm;
        let mut detector = KeyDetector::new(kb, DetectorParams::default());
        // a first press that the plane's own touch height finds, then five more at the biased level
        let mut heights = tap(hover, first, down, hold);
        let mut contacts = vec![8 + down - 1];
        for _ in 0..5 {
            contacts.push(heights.len() + 8 + down - 1);
            heights.extend(tap(hover + bias, bias, down, hold));
        }
        let mut events = Vec::new();
        for (frame, h) in heights.iter().enumerate() {
            events.extend(detector.push(frame, Some(&tips(&kb, centre, finger, *h, hover))));
        }
        events.extend(detector.finish());
        prop_assert_eq!(events.len(), 6, "events {:?}", events);
        // the contact frame is the one where the tap reaches its bottom, or at most two frames before it
        // (a low-biased finger crosses its learnt touch height a little early while its level is still
        // being learnt; never more)
        for (e, c) in events.iter().zip(&contacts) {
            prop_assert!(e.frame + 2 >= *c && e.frame <= *c, "event at {} for a contact at {c}", e.frame);
            prop_assert_eq!(e.key, 'f');
        }
        let level = detector.contact_level(mlfm_kinematics::Finger::ALL[finger]);
        prop_assert!((level - bias).abs() < 0.5 * bias.abs() + 1.5, "level {level} for a bias {bias}");
    }
}

proptest! {
    /// A press that bottoms out far inside the desk — a fit gone wrong, not a bias — leaves the
    /// finger's contact level where it was: the presses after it are found at the plane.
    #[test]
    fn a_press_deep_in_the_desk_teaches_no_level(finger in 1usize..5, deep in 9.0f64..40.0, hover in 14.0f64..30.0,
                                                  down in 2usize..5, hold in 1usize..4) {
        let kb = keyboard();
        let cell = key_cells().into_iter().find(|c| c.key == 'f').unwrap();
        let centre = kb.origin + (kb.row_dir * cell.u + kb.col_dir * cell.v) * kb.pitch_mm;
        let mut detector = KeyDetector::new(kb, DetectorParams::default());
        let mut heights = tap(hover, -deep, down, hold);
        for _ in 0..4 {
            heights.extend(tap(hover, 0.0, down, hold));
        }
        let mut events = Vec::new();
        for (frame, h) in heights.iter().enumerate() {
            events.extend(detector.push(frame, Some(&tips(&kb, centre, finger, *h, hover))));
        }
        events.extend(detector.finish());
        prop_assert_eq!(events.len(), 5, "events {:?}", events);
        let level = detector.contact_level(mlfm_kinematics::Finger::ALL[finger]);
        prop_assert!(level.abs() < 0.5, "level {level} after a press {deep} mm deep");
    }
}

/// The knuckles of `tips`: 60 mm back from each fingertip toward the typist and `lift` mm higher.
fn knuckles_over(kb: &Keyboard, tips: &[DVec3; 5], lift: [f64; 5]) -> [DVec3; 5] {
    std::array::from_fn(|i| {
        let flat = tips[i] - kb.normal() * kb.height(tips[i]);
        flat + kb.col_dir * 60.0 + kb.normal() * lift[i]
    })
}

proptest! {
    /// A press whose neighbours are dragged down most of the way with it (the hand's knuckles still) is
    /// found, for its key, once, when the knuckles are given.
    #[test]
    fn a_press_with_its_neighbours_dragged_along_is_found(key in 0usize..41, finger in 1usize..5,
                                                            hover in 24.0f64..30.0, drag in 0.4f64..0.8,
                                                            down in 2usize..5, hold in 1usize..4) {
        let kb = keyboard();
        let cell = key_cells()[key];
        let centre = kb.origin + (kb.row_dir * cell.u + kb.col_dir * cell.v) * kb.pitch_mm;
        let mut detector = KeyDetector::new(kb, DetectorParams::default());
        let mut events = Vec::new();
        for (frame, h) in tap(hover, 0.0, down, hold).into_iter().enumerate() {
            let mut t = tips(&kb, centre, finger, h, hover);
            for n in [finger - 1, finger + 1] {
                if (1..5).contains(&n) {
                    t[n] -= kb.normal() * drag * (hover - h);
                }
            }
            let k = knuckles_over(&kb, &t, [hover + 20.0; 5]);
            events.extend(detector.push_with_knuckles(frame, Some(&t), Some(&k)));
        }
        events.extend(detector.finish());
        prop_assert_eq!(events.len(), 1, "events {:?}", events);
        prop_assert_eq!(events[0].key, cell.key);
        prop_assert_eq!(events[0].finger.index(), finger);
    }

    /// A hand lowered onto the desk (knuckles and fingertips together) and four fingers curled down
    /// onto it together (a fist forming, the knuckles still) press nothing.
    #[test]
    fn a_hand_or_a_fist_coming_down_presses_nothing(hover in 12.0f64..30.0, down in 2usize..6, hold in 1usize..6,
                                                    fist in proptest::bool::ANY) {
        let kb = keyboard();
        let centre = kb.origin + (kb.row_dir * 6.0 + kb.col_dir) * kb.pitch_mm;
        let mut detector = KeyDetector::new(kb, DetectorParams::default());
        let mut events = Vec::new();
        for (frame, h) in tap(hover, 0.0, down, hold).into_iter().enumerate() {
            let mut t = tips(&kb, centre, 0, hover, hover);
            for tip in t.iter_mut().skip(1) {
                *tip -= kb.normal() * (hover - h);
            }
            let lift = if fist { [hover + 20.0; 5] } else { [h + 20.0; 5] };
            let k = knuckles_over(&kb, &t, lift);
            events.extend(detector.push_with_knuckles(frame, Some(&t), Some(&k)));
        }
        events.extend(detector.finish());
        prop_assert!(events.is_empty(), "events {:?}", events);
    }
}

/// A finger that touches a frame before another that came down much further was dragged along by it:
/// its press is withdrawn, the other's is the one reported.
#[test]
fn a_press_dragged_by_the_next_frames_deeper_one_is_withdrawn() {
    let kb = keyboard();
    let cell = key_cells().into_iter().find(|c| c.key == 'j').unwrap();
    let centre = kb.origin + (kb.row_dir * cell.u + kb.col_dir * cell.v) * kb.pitch_mm;
    let mut detector = KeyDetector::new(kb, DetectorParams::default());
    // the middle hovers at 8 mm and drops to the plane in frame 8; the index comes from 25 mm, at the
    // plane a frame later
    let (middle, index) = (2, 1);
    let middle_h = [8.0, 8.0, 8.0, 8.0, 8.0, 8.0, 8.0, 8.0, 0.0, 0.0, 0.0, 8.0, 8.0, 8.0];
    let index_h = [25.0, 25.0, 25.0, 25.0, 25.0, 25.0, 25.0, 25.0, 12.0, 0.0, 0.0, 12.0, 25.0, 25.0];
    let mut events = Vec::new();
    for frame in 0..middle_h.len() {
        let mut t = tips(&kb, centre, index, index_h[frame], 25.0);
        t[middle] += kb.normal() * (middle_h[frame] - 25.0);
        let k = knuckles_over(&kb, &t, [45.0; 5]);
        events.extend(detector.push_with_knuckles(frame, Some(&t), Some(&k)));
    }
    events.extend(detector.finish());
    assert_eq!(events.len(), 1, "events {events:?}");
    assert_eq!((events[0].finger.index(), events[0].key, events[0].frame), (index, 'j', 9));
}

/// Ring and little fingertip heights (mm) over a dozen frames: the ring at the plane in frame 8, the
/// little coming down from 30 mm to `little_h.0` in frame 8 and `little_h.1` in frames 9–10 (a press
/// whose fingertip is tracked short of the surface), or staying up; the knuckles still.
fn ring_beside_little(little_h: Option<(f64, f64)>, thumb_too: bool) -> Vec<mlfm_tracker::keyboard::KeyPress> {
    let kb = keyboard();
    let cell = key_cells().into_iter().find(|c| c.key == 'l').unwrap();
    let centre = kb.origin + (kb.row_dir * cell.u + kb.col_dir * cell.v) * kb.pitch_mm;
    let mut detector = KeyDetector::new(kb, DetectorParams::default());
    let (ring, little) = (3, 4);
    let ring_h = [10.0, 10.0, 10.0, 10.0, 10.0, 10.0, 10.0, 10.0, 1.0, 1.0, 1.0, 10.0, 10.0, 10.0, 10.0];
    let mut events = Vec::new();
    for (frame, r) in ring_h.iter().enumerate() {
        let mut t = tips(&kb, centre, ring, *r, 30.0);
        if let Some((first, stop)) = little_h {
            let h = match frame {
                0..=7 => 30.0,
                8 => first,
                9..=10 => stop,
                _ => 30.0,
            };
            t[little] += kb.normal() * (h - 30.0);
        }
        if thumb_too && (9..=10).contains(&frame) {
            // the thumb swinging down on its own, short of the surface
            t[0] -= kb.normal() * 20.0;
        }
        let k = knuckles_over(&kb, &t, [50.0; 5]);
        events.extend(detector.push_with_knuckles(frame, Some(&t), Some(&k)));
    }
    events.extend(detector.finish());
    events
}

/// A finger touching a frame before its neighbour comes down much further on its own was dragged along
/// by that neighbour, whose fingertip may be tracked short of the surface: its press is withdrawn,
/// and one whose neighbour outdid it in its own frame is not taken. Its press stands when the
/// neighbour stays up, and when it is the thumb that swings down.
#[test]
fn a_press_enslaved_by_a_neighbour_coming_down_more_is_withdrawn() {
    let alone = ring_beside_little(None, false);
    assert_eq!(alone.len(), 1, "events {alone:?}");
    assert_eq!((alone[0].finger.index(), alone[0].key, alone[0].frame), (3, 'l', 8));
    // the little outdoing the ring in the next frame, and in the ring's own frame
    for little in [(20.0, 6.0), (20.0, 8.0), (20.0, 10.0), (10.0, 10.0), (10.0, 30.0)] {
        let dragged = ring_beside_little(Some(little), false);
        assert!(dragged.is_empty(), "little at {little:?} mm over the plane: events {dragged:?}");
    }
    let thumb = ring_beside_little(None, true);
    assert_eq!(thumb.len(), 1, "events {thumb:?}");
    assert_eq!((thumb[0].finger.index(), thumb[0].key), (3, 'l'));
}
