//! The shoulder heading correction against the simulator's ground truth (docs/VALIDATION.md,
//! section 4): ten-minute simulated 6-axis sessions (per-sensor heading drift 1–10 °/min plus a
//! 1 °/√min walk, varied motion with rests, the trunk swaying and turning, random mountings,
//! 0.2° orientation noise, Q14), with the skin's artefact and the scapula's motion on (and,
//! as a second case, the skin rigid). Every session goes simulator wire bytes → decoder → T+N
//! calibration → `Calibration::apply` → shoulder and elbow heading filters →
//! `apply_heading_corrections` → `joint_angles`, scored against `joint_angles` of the true
//! (bone) segments after the first minute, beside the same session with every sensor's true
//! heading (the floor: what the skin alone costs).
//!
//! Fast test: two 3-minute sessions at the worst drift. The study:
//! `cargo test --release --test domain shoulder_study -- --ignored --nocapture`.

use crate::heading_sessions::{
    Session, Spec, elbow_corrections, humeral_rotations, shoulder_corrections, simulate, wrap_deg,
};
use armcap::heading::{
    Correction, OfflineMode, ShoulderHeading, ShoulderSettings, ShoulderUpdateCounts,
    apply_heading_corrections,
};
use armcap::kinematics::{SegmentOrientations, joint_angles};

/// Scoring starts after this, s.
const SCORE_FROM_S: f64 = 60.0;
/// The shoulder plane is scored only with the true elevation above this, ° (and outside the
/// plane's singularity margin).
const PLANE_MIN_ELEVATION_DEG: f64 = 20.0;

/// The variants of the study.
#[derive(Clone, Copy, Debug, PartialEq)]
enum Variant {
    Uncorrected,
    TrueHeadings,
    Offline,
    Causal,
    CausalQuatOnly,
}

impl Variant {
    const ALL: [Variant; 5] = [
        Variant::Uncorrected,
        Variant::TrueHeadings,
        Variant::Offline,
        Variant::Causal,
        Variant::CausalQuatOnly,
    ];

    fn name(self) -> &'static str {
        match self {
            Variant::Uncorrected => "uncorrected",
            Variant::TrueHeadings => "true headings (floor)",
            Variant::Offline => "offline",
            Variant::Causal => "causal",
            Variant::CausalQuatOnly => "causal, quaternions only",
        }
    }
}

/// Both corrections of every frame from the first free one.
struct Corrections {
    shoulder: Vec<Correction>,
    elbow: Vec<Correction>,
}

fn corrections(s: &Session, v: Variant) -> Option<Corrections> {
    let (raw, mode) = match v {
        Variant::Uncorrected | Variant::TrueHeadings => return None,
        Variant::Offline => (true, OfflineMode::Smoothed),
        Variant::Causal => (true, OfflineMode::Causal),
        Variant::CausalQuatOnly => (false, OfflineMode::Causal),
    };
    let shoulder = shoulder_corrections(s, raw, mode);
    let rotations = humeral_rotations(s, &shoulder);
    let elbow = elbow_corrections(s, raw, mode, Some(&rotations));
    Some(Corrections { shoulder, elbow })
}

/// RMS errors of one variant on one session, degrees.
#[derive(Clone, Copy, Debug, Default)]
struct Scores {
    plane: f64,
    rotation: f64,
    elevation: f64,
    flexion: f64,
    forearm: f64,
    /// RMS of the shoulder heading error (estimate − truth), when there is an estimate.
    heading: f64,
    /// Fraction of scored frames whose shoulder heading error was within 2σ.
    within_two_sigma: f64,
    /// Fraction of scored frames the shoulder filter said it cannot see.
    cannot_see: f64,
}

/// The true shoulder heading offset at frame `k`: the torso's drift since calibration minus
/// the upper arm's, rad (the correction that puts the upper arm back into the torso's frame).
fn true_shoulder_offset(s: &Session, k: usize) -> f64 {
    let d = |i: usize| s.drift_rad[k][i] - s.drift_at_calibration_rad[i];
    d(0) - d(1)
}

fn score(s: &Session, v: Variant, c: Option<&Corrections>) -> Scores {
    let model = s.model();
    let from = s.first_free_frame();
    let (mut sq, mut n, mut n_plane) = ([0.0f64; 6], 0usize, 0usize);
    let (mut covered, mut blind) = (0usize, 0usize);
    for k in from..s.t_s.len() {
        if s.t_s[k] < SCORE_FROM_S {
            continue;
        }
        let j = k - from;
        let g = match (v, c) {
            (Variant::TrueHeadings, _) => s.true_heading_segments(k),
            (_, Some(c)) => apply_heading_corrections(&s.segments(k), &c.shoulder[j], &c.elbow[j]),
            _ => s.segments(k),
        };
        let a = joint_angles(&model, &g);
        let t = joint_angles(&model, &SegmentOrientations::from_array(s.truth[k]));
        if t.plane_valid && t.shoulder_elevation_deg > PLANE_MIN_ELEVATION_DEG {
            sq[0] += wrap_deg(a.shoulder_plane_deg - t.shoulder_plane_deg).powi(2);
            n_plane += 1;
        }
        sq[1] += wrap_deg(a.shoulder_rotation_deg - t.shoulder_rotation_deg).powi(2);
        sq[2] += (a.shoulder_elevation_deg - t.shoulder_elevation_deg).powi(2);
        sq[3] += (a.elbow_flexion_deg - t.elbow_flexion_deg).powi(2);
        sq[4] += wrap_deg(a.forearm_rotation_deg - t.forearm_rotation_deg).powi(2);
        if let Some(c) = c {
            let e = wrap_deg((c.shoulder[j].offset_rad - true_shoulder_offset(s, k)).to_degrees());
            sq[5] += e * e;
            let sigma = c.shoulder[j].sigma_rad.to_degrees();
            covered += usize::from(e.abs() <= 2.0 * sigma);
            blind += usize::from(sigma > ShoulderSettings::DEFAULT.cannot_see_sigma_deg);
        }
        n += 1;
    }
    let rms = |x: f64, m: usize| (x / m.max(1) as f64).sqrt();
    Scores {
        plane: rms(sq[0], n_plane),
        rotation: rms(sq[1], n),
        elevation: rms(sq[2], n),
        flexion: rms(sq[3], n),
        forearm: rms(sq[4], n),
        heading: rms(sq[5], n),
        within_two_sigma: covered as f64 / n.max(1) as f64,
        cannot_see: blind as f64 / n.max(1) as f64,
    }
}

/// The live shoulder filter's update counts by measurement over the whole session.
fn update_counts(s: &Session) -> ShoulderUpdateCounts {
    let mut live = ShoulderHeading::new(ShoulderSettings::DEFAULT, s.model());
    for k in s.first_free_frame()..s.t_s.len() {
        live.update(s.t_s[k], &s.shoulder_input(k, true));
    }
    live.status().updates
}

/// Every variant's scores on one session, in [`Variant::ALL`] order.
fn score_all(s: &Session) -> Vec<Scores> {
    Variant::ALL
        .iter()
        .map(|v| score(s, *v, corrections(s, *v).as_ref()))
        .collect()
}

#[test]
fn the_correction_removes_shoulder_drift_on_three_minute_sessions() {
    for (seed, left) in [(201, false), (202, true)] {
        let mut spec = Spec::random(seed, 3.0, left).with_soft_tissue();
        // Torso and upper arm drift 20 °/min apart.
        spec.drift_deg_per_min = [10.0, -10.0, 4.0];
        let s = simulate(spec);
        let all = score_all(&s);
        let [none, floor, offline, causal, _] = [all[0], all[1], all[2], all[3], all[4]];
        eprintln!(
            "seed {seed}: uncorrected {none:?}\nfloor {floor:?}\noffline {offline:?}\ncausal {causal:?}"
        );
        assert!(
            none.plane > 10.0 && none.rotation > 10.0,
            "the drift must show uncorrected: {none:?}"
        );
        for (v, sc, bound) in [("offline", offline, 3.0), ("causal", causal, 4.0)] {
            assert!(
                sc.plane <= floor.plane + bound && sc.rotation <= floor.rotation + bound,
                "seed {seed} {v}: {sc:?} vs floor {floor:?}"
            );
            assert!(
                (sc.elevation - floor.elevation).abs() < 0.5,
                "seed {seed} {v}: elevation {sc:?} vs {floor:?}"
            );
            // The elbow, told the humerus's rotation, adds little to what the skin costs.
            assert!(
                sc.flexion <= floor.flexion + 0.75 && sc.forearm <= floor.forearm + 0.75,
                "seed {seed} {v}: elbow {sc:?} vs floor {floor:?}"
            );
        }
    }
}

/// The study of docs/VALIDATION.md section 4.
#[test]
#[ignore = "long: the ten-minute shoulder study (run with --release)"]
fn study_ten_minute_sessions() {
    let sessions: u64 = std::env::var("ARMCAP_HEADING_SESSIONS")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(20);
    let cases = [
        ("skin artefact and scapula on", true, 1.0),
        ("rigid skin, scapula on", false, 1.0),
        (
            "skin artefact and scapula on, trunk sway at 30 %",
            true,
            0.3,
        ),
        ("skin artefact and scapula on, trunk still", true, 0.0),
    ];
    for (case, soft, trunk) in cases {
        println!("\n### {case}\n");
        println!(
            "| session | drift °/min (torso, upper arm, forearm) | skin lag | variant | plane / rotation / elevation RMS | flexion / forearm RMS | shoulder heading RMS, within 2σ, cannot see |"
        );
        println!("|---|---|---|---|---|---|---|");
        let mut worst = vec![[0.0f64; 7]; Variant::ALL.len()];
        for seed in 1..=sessions {
            let spec = Spec::random(seed, 10.0, seed % 5 == 0);
            let spec = if soft {
                spec.with_soft_tissue()
            } else {
                spec.with_scapula_only()
            };
            let spec = Spec {
                trunk_scale: trunk,
                ..spec
            };
            let s = simulate(spec);
            let all = score_all(&s);
            let floor = all[1];
            let counts = update_counts(&s);
            for (i, (v, sc)) in Variant::ALL.iter().zip(&all).enumerate() {
                print_row(&s, *v, sc, (*v == Variant::Causal).then_some(counts));
                let excess = [
                    sc.plane - floor.plane,
                    sc.rotation - floor.rotation,
                    sc.elevation - floor.elevation,
                    sc.flexion - floor.flexion,
                    sc.forearm - floor.forearm,
                ];
                for (w, e) in worst[i].iter_mut().zip(excess) {
                    *w = w.max(e);
                }
                worst[i][5] = worst[i][5].max(sc.plane);
                worst[i][6] = worst[i][6].max(sc.rotation);
            }
        }
        print_summary(&worst);
    }
}

fn print_row(s: &Session, v: Variant, sc: &Scores, counts: Option<ShoulderUpdateCounts>) {
    let d = s.spec.drift_deg_per_min;
    let arm = if s.spec.left { " (left)" } else { "" };
    let mut heading = if matches!(v, Variant::Uncorrected | Variant::TrueHeadings) {
        "—".to_string()
    } else {
        format!(
            "{:.2}°, {:.0} %, {:.0} %",
            sc.heading,
            100.0 * sc.within_two_sigma,
            100.0 * sc.cannot_see
        )
    };
    if let Some(c) = counts {
        heading += &format!(
            " (updates: rigid {}, centre {}, range {})",
            c.rigid, c.centre, c.range_of_motion
        );
    }
    println!(
        "| {}{arm} | {:.1}, {:.1}, {:.1} | {:.0} % | {} | {:.2}° / {:.2}° / {:.2}° | {:.2}° / {:.2}° | {heading} |",
        s.spec.seed,
        d[0],
        d[1],
        d[2],
        100.0 * s.spec.tissue.upper_arm_axial_lag,
        v.name(),
        sc.plane,
        sc.rotation,
        sc.elevation,
        sc.flexion,
        sc.forearm,
    );
}

fn print_summary(worst: &[[f64; 7]]) {
    println!(
        "\n| variant | worst session: plane / rotation RMS | worst excess over the same session's floor: plane / rotation / elevation | flexion / forearm |"
    );
    println!("|---|---|---|---|");
    for (v, w) in Variant::ALL.iter().zip(worst) {
        println!(
            "| {} | {:.2}° / {:.2}° | {:+.2}° / {:+.2}° / {:+.2}° | {:+.2}° / {:+.2}° |",
            v.name(),
            w[5],
            w[6],
            w[0],
            w[1],
            w[2],
            w[3],
            w[4]
        );
    }
}
