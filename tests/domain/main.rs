//! The numeric core on synthetic truth: kinematics conventions and the truth suite, the fusion
//! filters, calibration and heading, the live pipeline on the simulated subject, set-up checks
//! and subject profiles, the soak run, and the long studies behind docs/VALIDATION.md and
//! docs/RELIABILITY.md (ignored; run one at a time with a filter and `--release`, e.g.
//! `cargo test --release --test domain heading_study -- --ignored --nocapture`).

#[path = "../support/mod.rs"]
#[allow(dead_code)] // shared with the other test binaries; this one uses part of it
mod support;

mod both_arms;
mod calibration_tpose_heading;
mod fusion_broad;
mod fusion_filter;
mod fusion_fuse;
mod fusion_magcal;
mod fusion_offline;
mod heading_sessions;
mod heading_study;
mod kinematics_conventions;
mod kinematics_truth;
mod kinematics_validation;
mod pipeline_heading;
mod pipeline_magcal;
mod pipeline_shoulder;
mod pipeline_truth;
mod setup_assign;
mod setup_checks;
mod shoulder_study;
mod sim_geometry;
mod soak;
mod subject_profile;
