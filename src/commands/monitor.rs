//! `armcap` / `armcap monitor`: the live monitor, as a TUI ([`super::tui`]) or headless
//! ([`super::headless`]), over the session engine. Flags and their resolution are
//! [`super::args`]'s.

use super::args::{MonitorArgs, resolve_config};
use crate::config::SourceKind;

/// Run the monitor.
pub fn run(args: MonitorArgs) -> anyhow::Result<()> {
    args.check()?;
    let mut cfg = resolve_config(&args)?;
    if let Some(dir) = &args.replay {
        cfg = super::source::replay_config(dir, &cfg, &args.source)?;
    } else if args.speed.is_some() && cfg.source.kind != SourceKind::Sim {
        let what = match cfg.source.kind {
            SourceKind::Udp => "a UDP port",
            _ => "a serial port",
        };
        anyhow::bail!("--speed works with --replay or the built-in simulator, not {what}");
    }
    if args.headless {
        super::headless::run_monitor(&args, &cfg)
    } else {
        super::tui::run(&args, &cfg)
    }
}
