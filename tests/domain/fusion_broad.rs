//! Fast BROAD check (first 60 s of trial 02, debug build): the causal and offline filters stay
//! within bounds on real data. Skips with a note when `../shared/data/broad` is absent. The full
//! evaluation is `cargo run --release --bin broad_eval`. BROAD: Laidig et al. 2021, CC-BY-4.0.

use std::path::Path;

use armcap::fusion::Settings;
use armcap::fusion::broad::{Trial, score};

const DIR: &str = "../shared/data/broad";
const TRIAL: &str = "02_undisturbed_slow_rotation_B";
/// 60 s at 285.714 Hz.
const ROWS: usize = 17_143;

#[test]
fn first_minute_of_trial_02_is_within_bounds() {
    let dir = Path::new(DIR);
    if !dir.join(format!("{TRIAL}.meta.json")).exists() {
        eprintln!("note: {DIR} not found; skipping the BROAD check");
        return;
    }
    let mut trial = Trial::load(dir, TRIAL).expect("trial loads");
    trial.truncate(ROWS);
    let s = score(&trial, &Settings::DEFAULT);
    eprintln!("{s:#?}");
    assert!(s.causal_9d.rows > 5000, "scored rows {}", s.causal_9d.rows);
    // Measured 0.69 / 0.41 / 1.10 (incl. 0.39 causal, 0.29 offline). The cut ends mid-motion, the
    // offline heading fit's worst case (one-sided local-linear fit); on whole trials offline wins.
    assert!(s.causal_9d.total_deg < 1.0, "causal 9D {:?}", s.causal_9d);
    assert!(
        s.causal_6d_aligned.total_deg < 0.6,
        "6D aligned {:?}",
        s.causal_6d_aligned
    );
    assert!(
        s.offline_9d.total_deg < 1.5,
        "offline 9D {:?}",
        s.offline_9d
    );
    let (off, causal) = (s.offline_9d.inclination_deg, s.causal_9d.inclination_deg);
    assert!(
        off < causal,
        "offline inclination {off} should beat causal {causal}"
    );
}
