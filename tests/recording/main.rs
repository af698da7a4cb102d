//! What armcap writes and sends, and what reads it back: sessions on disk (round trip,
//! truncation, corruption, kill -9, a full disk), replay and its clock, `export`, `process` and
//! `fuse` on sessions and CSV rows, the headless engine's report lines, OSC and LSL streams, and
//! the lab tools (OpenSim, Blender, pylsl) reading armcap's files and streams. Tests that open
//! LSL outlets take turns at the discovery port (`support::lsl`).

#[path = "../support/mod.rs"]
#[allow(dead_code)] // shared with the other test binaries; this one uses part of it
mod support;

mod both_arms_export;
mod csv_rows;
mod engine_parity;
mod export_cli;
mod export_flags;
mod export_formats;
mod headless_engine;
mod interop_scripts;
mod lsl_binary;
mod lsl_outlet;
mod lsl_pylsl;
mod osc_udp;
mod process_cli;
mod process_session;
mod recording_corrupt;
mod recording_disk_full;
mod recording_kill;
mod recording_replay;
mod recording_roundtrip;
mod recording_throughput;
mod recording_truncation;
mod replay_clock;
mod session_damage;
mod status_contract;
mod udp_parity;
