//! Helpers shared by the integration tests, one submodule per kind of rig. Owns no test of its
//! own; every test binary declares `mod support;` and uses the part it needs.

pub mod board;
pub mod both_arms;
pub mod firmware;
pub mod harness;
pub mod lsl;
pub mod pty;
pub mod subject;
pub mod synthetic;
pub mod tui_pty;
