//! The live pipeline against the simulator's ground truth, both arms: simulator wire bytes →
//! decoder → board quaternions (independent DMP headings) → guided T+N calibration (following
//! the subject cues) → joint angles, compared with the script's angles along the movements.

use armcap::config::Config;
use armcap::kinematics::Side;

use crate::support::harness::Harness;

/// Largest angle error (degrees) over the movement script after calibration, for `side`.
fn worst_error(side: Side) -> f64 {
    let mut cfg = Config::default();
    cfg.body.side = side;
    cfg.simulator.left = side == Side::Left;
    let mut h = Harness::new(&cfg);
    h.run_until(0.5);
    let done = h.calibrate();
    let mut worst: f64 = 0.0;
    let mut t = done + 2.0;
    while t < done + 30.0 {
        h.run_until(t);
        let (Some(angles), Some(truth)) = (&h.app.arm().angles, h.app.arm().truth) else {
            panic!("no angles at {t}")
        };
        for (i, (r, want)) in angles.readings.iter().zip(truth).enumerate() {
            // The plane is undefined near elevation 0/180 (flagged invalid) and the rotations
            // near the swing singularity; compare where the reading says it is valid.
            if r.valid && (i != 0 || truth[1] > 15.0) {
                worst = worst.max((r.value_deg - want).abs());
            }
        }
        t += 0.25;
    }
    worst
}

#[test]
fn right_arm_reads_the_truth_within_two_degrees() {
    let w = worst_error(Side::Right);
    eprintln!("right arm: worst {w:.3}°");
    assert!(w < 2.0, "worst error {w:.2}°");
}

#[test]
fn left_arm_reads_the_same_truth_within_two_degrees() {
    let w = worst_error(Side::Left);
    eprintln!("left arm: worst {w:.3}°");
    assert!(w < 2.0, "worst error {w:.2}°");
}
