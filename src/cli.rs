//! Command-line interface: clap definitions and dispatch to [`crate::commands`].
//!
//! Owns argument parsing and the process exit code. Each subcommand's flags live beside its
//! implementation in `src/commands/`, so this file only wires them together.

use clap::{Parser, Subcommand};

use crate::commands;

pub mod values;

/// Upper-limb motion capture from inertial sensors, in a terminal.
#[derive(Debug, Parser)]
#[command(name = "armcap", version, about)]
pub struct Cli {
    /// What to run; without a subcommand, the live monitor.
    #[command(subcommand)]
    pub command: Option<Command>,
    /// Options of the live monitor (used when no subcommand is given).
    #[command(flatten)]
    pub monitor: commands::args::MonitorArgs,
}

/// Subcommands.
#[derive(Debug, Subcommand)]
pub enum Command {
    /// The live monitor (TUI, or one JSON line a second with --headless).
    Monitor(Box<commands::args::MonitorArgs>),
    /// Calibrate and compute joint angles/positions from a quaternion CSV, offline.
    Process(commands::process::ProcessArgs),
    /// Fuse raw gyro/accel/mag CSV into orientation quaternions.
    Fuse(commands::fuse::FuseArgs),
    /// Record a session headless.
    Record(commands::record::RecordArgs),
    /// Export a recorded session (csv, bvh, sto, mot, osim, rom).
    Export(commands::export::ExportArgs),
    /// Run the simulated subject, e.g. on a pseudo-terminal (--pty).
    Simulate(commands::simulate::SimulateArgs),
    /// List serial ports.
    Ports(commands::ports::PortsArgs),
}

/// Parse the command line, run, and turn the outcome into an exit code.
pub fn main() -> std::process::ExitCode {
    let cli = Cli::parse();
    let top = cli.monitor;
    let result = match cli.command {
        None => commands::monitor::run(top),
        Some(Command::Monitor(a)) => commands::monitor::run(a.or(top)),
        Some(Command::Record(_)) if top.is_set_beyond_source() => Err(anyhow::anyhow!(
            "--headless, --fps, --replay and --speed are monitor flags: `record` does not take              them"
        )),
        Some(Command::Record(mut a)) => {
            a.source = a.source.or(top.source);
            commands::record::run(a)
        }
        Some(_) if top.is_set() => Err(anyhow::anyhow!(
            "monitor flags (--config, --port, …) before this subcommand have no effect: \
             put the subcommand's own flags after its name"
        )),
        Some(Command::Process(a)) => commands::process::run(a),
        Some(Command::Fuse(a)) => commands::fuse::run(a),
        Some(Command::Export(a)) => commands::export::run(a),
        Some(Command::Simulate(a)) => commands::simulate::run(a),
        Some(Command::Ports(a)) => commands::ports::run(a),
    };
    match result {
        Ok(()) => std::process::ExitCode::SUCCESS,
        // `-o - | head`: the reader has what it wanted; end quietly, as `cat` would.
        Err(e) if e.is::<commands::output::StdoutClosed>() => std::process::ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("armcap: {e:#}");
            std::process::ExitCode::FAILURE
        }
    }
}
