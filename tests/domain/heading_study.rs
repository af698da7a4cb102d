//! The elbow heading correction against the simulator's ground truth (docs/VALIDATION.md,
//! section 4): simulated 6-axis sessions with per-sensor heading drift plus a random walk,
//! elbow axes tilted from the segment axes, random mountings, 0.2° orientation noise and Q14
//! wire quantisation, varied arm motion with rests. Every session goes simulator wire bytes →
//! decoder → T+N calibration (`capture_pose`, `solve_tpose_npose`) → `Calibration::apply` →
//! the heading filter → `joint_angles`, and is scored against `joint_angles` of the true
//! segments after the first minute (for the short sessions, after 30 s).
//!
//! Fast tests run 2-minute sessions. The study: `cargo test --release --test domain heading_study --
//! --ignored --nocapture` (20 ten-minute sessions). With `ARMCAP_HEADING_CSV=DIR` it also
//! writes one CSV per session for `scripts/heading_qmt.py` (the comparison with qmt).

use std::fmt::Write as _;
use std::path::Path;

use crate::heading_sessions::{
    Session, Spec, elbow_corrections, humeral_rotations, shoulder_corrections, simulate, wrap_deg,
};
use armcap::heading::{Correction, OfflineMode, ShoulderDrift, ShoulderDriftSettings};
use armcap::kinematics::{SegmentOrientations, joint_angles};
use glam::{DQuat, DVec3};

/// How one variant did on one session.
#[derive(Clone, Copy, Debug, Default)]
struct Scores {
    flexion_rms: f64,
    forearm_rms: f64,
    flexion_worst: f64,
    forearm_worst: f64,
    /// Largest change of the correction between consecutive frames, in units of its σ.
    worst_jump_sigma: f64,
    /// Fraction of scored frames where the heading error was within 2σ.
    within_two_sigma: f64,
}

/// The variants of the study.
#[derive(Clone, Copy, Debug, PartialEq)]
enum Variant {
    Uncorrected,
    Causal,
    Smoothed,
    CausalQuatOnly,
    SmoothedQuatOnly,
}

impl Variant {
    const ALL: [Variant; 5] = [
        Variant::Uncorrected,
        Variant::Smoothed,
        Variant::Causal,
        Variant::CausalQuatOnly,
        Variant::SmoothedQuatOnly,
    ];

    fn name(self) -> &'static str {
        match self {
            Variant::Uncorrected => "uncorrected",
            Variant::Causal => "causal",
            Variant::Smoothed => "offline",
            Variant::CausalQuatOnly => "causal, quaternions only",
            Variant::SmoothedQuatOnly => "offline, quaternions only",
        }
    }

    fn corrections(self, s: &Session) -> Vec<Correction> {
        let from = s.first_free_frame();
        let n = s.t_s.len() - from;
        match self {
            Variant::Uncorrected => vec![Correction::NONE; n],
            Variant::Causal => elbow_corrections(s, true, OfflineMode::Causal, None),
            Variant::Smoothed => elbow_corrections(s, true, OfflineMode::Smoothed, None),
            Variant::CausalQuatOnly => elbow_corrections(s, false, OfflineMode::Causal, None),
            Variant::SmoothedQuatOnly => elbow_corrections(s, false, OfflineMode::Smoothed, None),
        }
    }
}

/// The heading offset that makes frame `k`'s measured forearm agree with the truth relative to
/// the upper arm (twist about world +Y), rad; noisy like the frame itself.
fn frame_offset(s: &Session, k: usize) -> f64 {
    let (g, t) = (s.segments(k), s.truth[k]);
    let w = g.upper_arm * t[1].conjugate() * t[2] * g.forearm.conjugate();
    let w = if w.w < 0.0 { -w } else { w };
    2.0 * w.y.atan2(w.w)
}

/// The true offset of every frame from the first free one, rad, without the frames' noise:
/// the simulated drift of upper arm minus forearm, plus the calibration's constant heading
/// error (the mean difference of the noisy per-frame offsets from the drift).
fn true_offsets(s: &Session) -> Vec<f64> {
    let from = s.first_free_frame();
    let drift: Vec<f64> = (from..s.t_s.len())
        .map(|k| s.drift_rad[k][1] - s.drift_rad[k][2])
        .collect();
    let unwrap = |a: f64| (a + std::f64::consts::PI).rem_euclid(std::f64::consts::TAU);
    let constant = (from..s.t_s.len())
        .map(|k| unwrap(frame_offset(s, k) - drift[k - from]) - std::f64::consts::PI)
        .sum::<f64>()
        / drift.len() as f64;
    drift.iter().map(|d| d + constant).collect()
}

/// Score `corr` (one per frame from the first free frame) on frames after `score_from_s`.
fn score(s: &Session, corr: &[Correction], score_from_s: f64) -> Scores {
    score_on(s, corr, score_from_s, |k| s.segments(k))
}

/// Drift-free sensors with the same noise and skin, uncorrected: every sensor's true heading
/// drift removed (the floor the elbow correction is held to under soft-tissue artefact).
fn score_floor(s: &Session, score_from_s: f64) -> Scores {
    let n = s.t_s.len() - s.first_free_frame();
    score_on(s, &vec![Correction::NONE; n], score_from_s, |k| {
        s.true_heading_segments(k)
    })
}

/// Score `corr` applied to the forearm of `segments(k)`.
fn score_on(
    s: &Session,
    corr: &[Correction],
    score_from_s: f64,
    segments: impl Fn(usize) -> SegmentOrientations,
) -> Scores {
    let model = s.model();
    let from = s.first_free_frame();
    let (mut sq, mut n, mut covered) = ([0.0; 2], 0usize, 0usize);
    let mut out = Scores::default();
    let truth_offset = true_offsets(s);
    for (j, c) in corr.iter().enumerate() {
        let k = from + j;
        if j > 0 {
            let step = (c.offset_rad - corr[j - 1].offset_rad).abs();
            let sigma = corr[j - 1].sigma_rad.max(1e-9);
            out.worst_jump_sigma = out.worst_jump_sigma.max(step / sigma);
        }
        if s.t_s[k] < score_from_s {
            continue;
        }
        let mut g = segments(k);
        g.forearm = c.rotation() * g.forearm;
        let a = joint_angles(&model, &g);
        let truth = joint_angles(&model, &SegmentOrientations::from_array(s.truth[k]));
        let e = [
            a.elbow_flexion_deg - truth.elbow_flexion_deg,
            wrap_deg(a.forearm_rotation_deg - truth.forearm_rotation_deg),
        ];
        sq[0] += e[0] * e[0];
        sq[1] += e[1] * e[1];
        out.flexion_worst = out.flexion_worst.max(e[0].abs());
        out.forearm_worst = out.forearm_worst.max(e[1].abs());
        let heading_error = wrap_deg((truth_offset[j] - c.offset_rad).to_degrees()).abs();
        covered += usize::from(heading_error <= 2.0 * c.sigma_rad.to_degrees());
        n += 1;
    }
    out.flexion_rms = (sq[0] / n as f64).sqrt();
    out.forearm_rms = (sq[1] / n as f64).sqrt();
    out.within_two_sigma = covered as f64 / n as f64;
    out
}

/// What drift does to the shoulder, and the detector.
#[derive(Clone, Copy, Debug, Default)]
struct ShoulderFigures {
    /// Uncorrected RMS after the first minute, degrees: plane (elevation > 20°), rotation,
    /// elevation.
    rms: [f64; 3],
    /// True torso/upper-arm heading drift since calibration at the end, and the detector's
    /// bound then (never reset), degrees.
    end_drift: [f64; 2],
    /// Prompts when every prompt is obeyed at once (a perfect heading reset).
    prompts: usize,
    /// Largest true shoulder drift since the last reset when a prompt came, degrees.
    worst_at_prompt: f64,
}

fn shoulder_figures(s: &Session, corr: &[Correction]) -> ShoulderFigures {
    let model = s.model();
    let from = s.first_free_frame();
    let pair = |k: usize| s.drift_rad[k][1] - s.drift_rad[k][0];
    let mut never = ShoulderDrift::new(ShoulderDriftSettings::DEFAULT);
    let mut obeyed = never.clone();
    never.reset(s.t_s[from], 0.0);
    obeyed.reset(s.t_s[from], 0.0);
    let (mut reference, mut out) = (from, ShoulderFigures::default());
    let (mut sq, mut n) = ([0.0; 3], 0usize);
    for (j, c) in corr.iter().enumerate() {
        let k = from + j;
        never.update(s.t_s[k], c.offset_rad, c.sigma_rad);
        obeyed.update(s.t_s[k], c.offset_rad, c.sigma_rad);
        let since = (pair(k) - pair(reference)).to_degrees().abs();
        if obeyed.status().is_some_and(|d| d.reset_due) {
            out.prompts += 1;
            out.worst_at_prompt = out.worst_at_prompt.max(since);
            obeyed.reset(s.t_s[k], c.offset_rad);
            reference = k;
        }
        if s.t_s[k] < 60.0 {
            continue;
        }
        let a = joint_angles(&model, &s.segments(k));
        let t = joint_angles(&model, &SegmentOrientations::from_array(s.truth[k]));
        if t.plane_valid && t.shoulder_elevation_deg > 20.0 {
            sq[0] += wrap_deg(a.shoulder_plane_deg - t.shoulder_plane_deg).powi(2);
        }
        sq[1] += wrap_deg(a.shoulder_rotation_deg - t.shoulder_rotation_deg).powi(2);
        sq[2] += (a.shoulder_elevation_deg - t.shoulder_elevation_deg).powi(2);
        n += 1;
    }
    out.rms = sq.map(|v| (v / n as f64).sqrt());
    let last = s.t_s.len() - 1;
    out.end_drift = [
        (pair(last) - pair(from)).to_degrees().abs(),
        never.status().map_or(0.0, |d| d.bound_deg),
    ];
    out
}

/// Write frame data for the qmt comparison script.
fn write_csv(dir: &Path, s: &Session, runs: &[(Variant, Vec<Correction>)]) {
    let from = s.first_free_frame();
    let mut out = String::new();
    let (j1, j2) = (s.axes[0], s.axes[1]);
    let _ = writeln!(
        out,
        "# seed={} left={} drift_deg_per_min={:?} flexion_axis={},{},{} pronation_axis={},{},{}",
        s.spec.seed, s.spec.left, s.spec.drift_deg_per_min, j1.x, j1.y, j1.z, j2.x, j2.y, j2.z
    );
    let mut header = String::from(
        "t,ua_w,ua_x,ua_y,ua_z,fa_w,fa_x,fa_y,fa_z,gua_x,gua_y,gua_z,gfa_x,gfa_y,gfa_z,\
         true_flexion,true_forearm,true_offset",
    );
    for (v, _) in runs {
        let _ = write!(header, ",offset_{}", v.name().replace([',', ' '], "_"));
    }
    let _ = writeln!(out, "{header}");
    let truth_offset = true_offsets(s);
    for k in from..s.t_s.len() {
        let g = s.segments(k);
        let input = s.elbow_input(k, true);
        let [wu, wf] = input.rates_segment_radps.unwrap_or([DVec3::ZERO; 2]);
        let truth = joint_angles(&s.model(), &SegmentOrientations::from_array(s.truth[k]));
        let q = |q: DQuat| format!("{:.9},{:.9},{:.9},{:.9}", q.w, q.x, q.y, q.z);
        let v = |v: DVec3| format!("{:.6},{:.6},{:.6}", v.x, v.y, v.z);
        let _ = write!(
            out,
            "{:.5},{},{},{},{},{:.5},{:.5},{:.8}",
            s.t_s[k],
            q(g.upper_arm),
            q(g.forearm),
            v(wu),
            v(wf),
            truth.elbow_flexion_deg,
            truth.forearm_rotation_deg,
            truth_offset[k - from]
        );
        for (_, c) in runs {
            let _ = write!(out, ",{:.8}", c[k - from].offset_rad);
        }
        out.push('\n');
    }
    let path = dir.join(format!("session_{:02}.csv", s.spec.seed));
    std::fs::write(&path, out).expect("write CSV");
}

#[test]
fn the_correction_removes_drift_on_two_minute_sessions() {
    for (seed, left) in [(101, false), (102, true), (103, false)] {
        let mut spec = Spec::random(seed, 2.0, left);
        // The worst drifts: forearm and upper arm 10 °/min in opposite directions.
        spec.drift_deg_per_min = [4.0, 10.0, -10.0];
        let s = simulate(spec);
        let none = score(&s, &Variant::Uncorrected.corrections(&s), 30.0);
        eprintln!("seed {seed}: uncorrected {none:?}");
        assert!(
            none.flexion_rms > 4.0 && none.forearm_rms > 4.0,
            "drift must be visible without correction: {none:?}"
        );
        for v in [
            Variant::Causal,
            Variant::CausalQuatOnly,
            Variant::Smoothed,
            Variant::SmoothedQuatOnly,
        ] {
            let sc = score(&s, &v.corrections(&s), 30.0);
            eprintln!("seed {seed}: {} {sc:?}", v.name());
            let bound = if matches!(v, Variant::Smoothed | Variant::SmoothedQuatOnly) {
                1.5
            } else {
                2.0
            };
            assert!(
                sc.flexion_rms <= bound && sc.forearm_rms <= bound,
                "seed {seed} {}: {sc:?}",
                v.name()
            );
            assert!(sc.worst_jump_sigma <= 1.0, "{}: {sc:?}", v.name());
        }
    }
}

/// The study of docs/VALIDATION.md section 4.
#[test]
#[ignore = "long: the ten-minute simulation study (run with --release)"]
fn study_ten_minute_sessions() {
    let sessions: u64 = std::env::var("ARMCAP_HEADING_SESSIONS")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(20);
    let csv_dir = std::env::var_os("ARMCAP_HEADING_CSV").map(std::path::PathBuf::from);
    if let Some(d) = &csv_dir {
        std::fs::create_dir_all(d).expect("create CSV directory");
    }
    println!(
        "| session | drift °/min (torso, upper arm, forearm) | variant | flexion RMS / worst | forearm rotation RMS / worst | within 2σ | worst step / σ |"
    );
    println!("|---|---|---|---|---|---|---|");
    let mut worst = vec![[0.0f64; 2]; Variant::ALL.len()];
    let mut shoulder = Vec::new();
    for seed in 1..=sessions {
        let s = simulate(Spec::random(seed, 10.0, seed % 5 == 0));
        let runs: Vec<(Variant, Vec<Correction>)> = Variant::ALL
            .iter()
            .map(|v| (*v, v.corrections(&s)))
            .collect();
        for (i, (v, c)) in runs.iter().enumerate() {
            let sc = score(&s, c, 60.0);
            worst[i][0] = worst[i][0].max(sc.flexion_rms);
            worst[i][1] = worst[i][1].max(sc.forearm_rms);
            print_session_row(&s.spec, *v, &sc);
        }
        shoulder.push(shoulder_figures(&s, &runs[2].1));
        if let Some(d) = &csv_dir {
            write_csv(d, &s, &runs);
        }
    }
    println!("\n| variant | worst session flexion RMS | worst session forearm rotation RMS |");
    println!("|---|---|---|");
    for (v, w) in Variant::ALL.iter().zip(&worst) {
        println!("| {} | {:.2}° | {:.2}° |", v.name(), w[0], w[1]);
    }
    print_shoulder_table(&shoulder);
}

fn print_session_row(spec: &Spec, v: Variant, sc: &Scores) {
    let d = spec.drift_deg_per_min;
    let arm = if spec.left { " (left)" } else { "" };
    println!(
        "| {}{arm} | {:.1}, {:.1}, {:.1} | {} | {:.2} / {:.1} | {:.2} / {:.1} | {:.0} % | {:.2} |",
        spec.seed,
        d[0],
        d[1],
        d[2],
        v.name(),
        sc.flexion_rms,
        sc.flexion_worst,
        sc.forearm_rms,
        sc.forearm_worst,
        100.0 * sc.within_two_sigma,
        sc.worst_jump_sigma
    );
}

fn print_shoulder_table(shoulder: &[ShoulderFigures]) {
    println!(
        "\n| session | shoulder plane / rotation / elevation RMS, uncorrected | true shoulder \
         drift at 10 min / detector's bound | prompts (obeyed) | worst drift at a prompt |"
    );
    println!("|---|---|---|---|---|");
    for (i, f) in shoulder.iter().enumerate() {
        println!(
            "| {} | {:.1}° / {:.1}° / {:.2}° | {:.1}° / {:.1}° | {} | {:.1}° |",
            i + 1,
            f.rms[0],
            f.rms[1],
            f.rms[2],
            f.end_drift[0],
            f.end_drift[1],
            f.prompts,
            f.worst_at_prompt
        );
    }
}

/// The elbow correction under the skin's artefact (docs/VALIDATION.md section 3): the same
/// sessions with the upper-arm skin lagging axial rotation and tilting with the biceps, the
/// forearm skin lagging pronation, and a wobble; scored against the bones, and against
/// drift-free sensors with the same artefact, uncorrected (the floor). The elbow filter runs
/// alone (the skin state follows the upper-arm sensor's own turns) and told the humerus's axial
/// rotation read with the shoulder filter's correction (as when both run).
#[test]
#[ignore = "long: the ten-minute simulation study under soft-tissue artefact (run with --release)"]
fn study_elbow_under_soft_tissue() {
    let sessions: u64 = std::env::var("ARMCAP_HEADING_SESSIONS")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(20);
    let runs = [
        ("offline, elbow alone", true, OfflineMode::Smoothed, false),
        ("causal, elbow alone", true, OfflineMode::Causal, false),
        (
            "causal, elbow alone, quaternions only",
            false,
            OfflineMode::Causal,
            false,
        ),
        (
            "offline, with the shoulder's rotation",
            true,
            OfflineMode::Smoothed,
            true,
        ),
        (
            "causal, with the shoulder's rotation",
            true,
            OfflineMode::Causal,
            true,
        ),
        (
            "causal, with the shoulder's rotation, quaternions only",
            false,
            OfflineMode::Causal,
            true,
        ),
    ];
    println!(
        "| session | upper-arm lag / bulge | drift-free, uncorrected (floor): flexion / forearm RMS | variant | flexion / forearm RMS | added over the floor |"
    );
    println!("|---|---|---|---|---|---|");
    let mut worst = [[0.0f64; 2]; 6];
    let mut worst_floor = [0.0f64; 2];
    for seed in 1..=sessions {
        let s = simulate(Spec::random(seed, 10.0, seed % 5 == 0).with_soft_tissue());
        let floor = score_floor(&s, 60.0);
        worst_floor = [
            worst_floor[0].max(floor.flexion_rms),
            worst_floor[1].max(floor.forearm_rms),
        ];
        let t = s.spec.tissue;
        for (i, (name, raw, mode, told)) in runs.iter().enumerate() {
            let rotations =
                told.then(|| humeral_rotations(&s, &shoulder_corrections(&s, *raw, *mode)));
            let c = elbow_corrections(&s, *raw, *mode, rotations.as_deref());
            let sc = score(&s, &c, 60.0);
            let added = [
                sc.flexion_rms - floor.flexion_rms,
                sc.forearm_rms - floor.forearm_rms,
            ];
            worst[i] = [worst[i][0].max(added[0]), worst[i][1].max(added[1])];
            let arm = if s.spec.left { " (left)" } else { "" };
            println!(
                "| {seed}{arm} | {:.0} % / {:.1}° | {:.2}° / {:.2}° | {name} | {:.2}° / {:.2}° | {:+.2}° / {:+.2}° |",
                100.0 * t.upper_arm_axial_lag,
                t.bulge_tilt_deg,
                floor.flexion_rms,
                floor.forearm_rms,
                sc.flexion_rms,
                sc.forearm_rms,
                added[0],
                added[1]
            );
        }
    }
    println!(
        "\n| variant | worst added over the floor: flexion / forearm rotation | worst floor |"
    );
    println!("|---|---|---|");
    for ((name, ..), w) in runs.iter().zip(&worst) {
        println!(
            "| {name} | {:+.2}° / {:+.2}° | {:.2}° / {:.2}° |",
            w[0], w[1], worst_floor[0], worst_floor[1]
        );
    }
}
