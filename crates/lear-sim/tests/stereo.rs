//! A stereo run of the simulator: the right camera's events are the scene seen from the
//! right of the left camera (its view shifted by the disparity), and its own.

mod common;

use common::tiny;
use lear_sim::{EventSink, SimConfig, SimEvent, preset, simulate};
use nalgebra::Isometry3;

/// The left camera's events only.
struct Collect(Vec<SimEvent>);
impl EventSink for Collect {
    fn push(&mut self, events: &[SimEvent]) -> Result<(), Box<dyn std::error::Error + Send + Sync>> {
        self.0.extend_from_slice(events);
        Ok(())
    }
}

/// Both cameras' events, for a stereo run.
#[derive(Default)]
struct Stereo {
    left: Vec<SimEvent>,
    right: Vec<SimEvent>,
}
impl EventSink for Stereo {
    fn push(&mut self, events: &[SimEvent]) -> Result<(), Box<dyn std::error::Error + Send + Sync>> {
        self.left.extend_from_slice(events);
        Ok(())
    }
    fn push_right(&mut self, events: &[SimEvent]) -> Result<(), Box<dyn std::error::Error + Send + Sync>> {
        self.right.extend_from_slice(events);
        Ok(())
    }
}

/// The right camera sees the scene shifted left by its disparity f·b/Z: the horizontal
/// shift that best aligns the two cameras' event counts is negative and about the
/// disparity of the room's walls; a mono sink refuses a stereo run.
#[test]
fn the_right_camera_sees_the_left_view_shifted_by_the_disparity() {
    let config = SimConfig { right_baseline_m: 0.3, ..tiny() };
    let mut sink = Stereo::default();
    let seq = simulate(&preset("indoor", 4).unwrap(), &config, &mut sink, &mut |_| {}).unwrap();
    assert_eq!(seq.rig.left_from_right, Some(Isometry3::translation(0.3, 0.0, 0.0)));
    assert_eq!((seq.event_count, seq.right_event_count), (sink.left.len() as u64, sink.right.len() as u64));
    assert!(sink.right.len() > 1000 && sink.right.windows(2).all(|w| w[0].t_us <= w[1].t_us));
    let (w, h) = (config.width, config.height);
    let counts = |events: &[SimEvent]| {
        let mut c = vec![0f64; w * h];
        events.iter().for_each(|e| c[e.y as usize * w + e.x as usize] += 1.0);
        c
    };
    let (l, r) = (counts(&sink.left), counts(&sink.right));
    // Normalised correlation of L(x, y) with R(x + s, y).
    let score = |s: i64| {
        let (mut lr, mut ll, mut rr) = (0.0, 0.0, 0.0);
        for y in 0..h {
            for x in 0..w as i64 {
                let xr = x + s;
                if (0..w as i64).contains(&xr) {
                    let (a, b) = (l[y * w + x as usize], r[y * w + xr as usize]);
                    (lr, ll, rr) = (lr + a * b, ll + a * a, rr + b * b);
                }
            }
        }
        lr / (ll * rr).sqrt().max(1e-9)
    };
    let best = (-40..=40).max_by(|&a, &b| score(a).total_cmp(&score(b))).unwrap();
    // f ≈ 129 px at 160 px wide, b = 0.3 m, walls 1.5–6 m away: 6–26 px.
    assert!((-30..=-3).contains(&best), "best shift {best} px (score {:.2} vs {:.2} at 0)", score(best), score(0));
    assert!(simulate(&preset("indoor", 4).unwrap(), &config, &mut Collect(Vec::new()), &mut |_| {}).is_err());
}
