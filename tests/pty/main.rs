//! Everything that makes a pseudo-terminal, in one process: the acquisition thread and the real
//! binary against faulty streams on a pty (and, `udp_acquisition`, on a loopback UDP socket under
//! a flood), the simulator served on a pty, a fake board, the TUI
//! in a portable-pty screen (end to end, small terminals, terminal restore on signals), and the
//! operator mistakes checked through one. One process so one lock covers every pty fd:
//! `TTYPort::pair` and portable-pty's `openpty` make fds that are not close-on-exec at first, so
//! every pty is made and every child started under `support::pty`'s fd lock (`pty::spawn`,
//! `pty::output`, `pty::status`), never with a bare `Command::spawn`/`output`/`status`.

#[path = "../support/mod.rs"]
#[allow(dead_code)] // shared with the other test binaries; this one uses part of it
mod support;

mod acquisition_commands;
mod bad_input;
mod bad_input_context;
mod e2e_tui;
mod e2e_tui_keys;
mod e2e_tui_small;
mod faults_pty;
mod headless_words;
mod pty_acquisition;
mod pty_headless;
mod pty_simulate;
mod pty_simulate_cues;
mod record_sources;
mod recording_meta;
mod terminal_restore;
mod udp_acquisition;
mod udp_mixed;
