//! The monitor's screen rendered into ratatui's `TestBackend` from the real pipeline on injected
//! time, compared with the committed insta snapshots in `snapshots/` (named
//! `tui__<module>__<name>.snap` after the module path).

#[path = "../support/mod.rs"]
#[allow(dead_code)] // shared with the other test binaries; this one uses part of it
mod support;

mod boards_pane;
mod both_arms;
mod ui_replay;
mod ui_snapshots;
