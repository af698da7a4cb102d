//! The command line through the real binary: every flag of every subcommand shown to change the
//! output or be refused (`flag_walk`), every invalid config in `tests/fixtures/config/` refused
//! with its message, and subject profiles and body flags. No pseudo-terminal here: the tests
//! that make one run in `tests/pty`.

#[path = "../support/mod.rs"]
#[allow(dead_code)] // shared with the other test binaries; this one uses part of it
mod support;

mod config_fixtures;
mod flag_walk;
mod subject_cli;
mod udp_cli;
