//! The firmware checked from Rust: its host programs built with g++ (once per program for the
//! whole binary, see `support::firmware`) and their output decoded by armcap's frame codec.
//! Every test skips loudly without g++.

#[path = "../support/mod.rs"]
#[allow(dead_code)] // shared with the other test binaries; this one uses part of it
mod support;

mod firmware_crosslang;
mod firmware_sim;
mod firmware_wireless;
