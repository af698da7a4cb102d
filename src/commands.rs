//! Subcommand implementations: each file owns its flags (`…Args`) and a `run` function.
//!
//! These are the binary's edges: they may read files, open ports and print, and they turn
//! library errors into `anyhow` errors with context naming the file or port.

pub mod args;
pub mod export;
pub mod fuse;
pub mod headless;
pub mod monitor;
pub mod output;
pub mod ports;
pub mod ports_udp;
pub mod process;
pub mod record;
pub mod simulate;
pub mod source;
pub mod tui;
