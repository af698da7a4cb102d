//! What the operator reads in the log pane: link changes, device messages, decoder problems.
//!
//! Owns the wording and the rate limit (a noisy link must not flood the log: the first problem
//! of each kind is logged at once, the rest as one summary per interval). Writes through the
//! `log` crate only.

use std::collections::BTreeMap;

use crate::acquisition::{Event, LinkState};
use crate::protocol::{Message, Problem};

/// Decoder problems are summarised at most this often, s.
const SUMMARY_PERIOD_S: f64 = 2.0;
/// Chatter lines logged per summary period before they are only counted.
const CHATTER_PER_PERIOD: u32 = 5;

/// Turns acquisition events into log lines, rate-limited.
#[derive(Debug, Default)]
pub struct EventLog {
    period_start_s: f64,
    problems: BTreeMap<&'static str, u64>,
    seen_kinds: BTreeMap<&'static str, bool>,
    chatter: u32,
    status_errors: BTreeMap<u8, u8>,
    last_hello: Option<crate::protocol::DeviceInfo>,
    /// Each board's state, reboots and conflicts as last logged.
    boards: BTreeMap<String, (&'static str, u64, Vec<u8>)>,
}

fn problem_kind(p: &Problem) -> &'static str {
    match p {
        Problem::Crc => "CRC error",
        Problem::Framing => "framing error",
        Problem::Parse(_) => "parse error",
    }
}

impl EventLog {
    /// Log what `ev` means for the operator.
    pub fn on_event(&mut self, ev: &Event, now_s: f64) {
        self.flush_if_due(now_s);
        match ev {
            Event::Link(LinkState::Connected { path }) => log::info!("link: connected to {path}"),
            Event::Link(LinkState::Disconnected { reason }) => {
                log::warn!("link: {reason} (retrying)")
            }
            Event::Link(LinkState::Stopped) => log::info!("link: stopped"),
            Event::Link(LinkState::Connecting) => log::info!("link: connecting"),
            Event::Device(m) => self.on_message(m),
            Event::Boards(r) => self.on_boards(r),
            Event::Sample(_)
            | Event::Stats(_)
            | Event::CaptureStarted { .. }
            | Event::CaptureStopped => {}
        }
    }

    fn on_message(&mut self, m: &Message) {
        match m {
            Message::Hello(info) => {
                // Devices repeat HELLO every few seconds: log it when it says something new.
                if self.last_hello.as_ref() != Some(info) {
                    log::info!(
                        "device: {} with {} sensor(s)",
                        info.firmware,
                        info.sensors.len()
                    );
                    self.last_hello = Some(info.clone());
                }
            }
            Message::Status(st) => {
                for s in &st.sensors {
                    let before = self.status_errors.insert(s.id, s.err).unwrap_or(0);
                    if s.err != before && s.err != 0 {
                        log::warn!(
                            "device: sensor {} error 0x{:02x} (state {})",
                            s.id,
                            s.err,
                            s.state
                        );
                    }
                }
            }
            Message::Log { level, text } => match level {
                0 => log::error!("device: {text}"),
                1 => log::warn!("device: {text}"),
                2 => log::info!("device: {text}"),
                _ => log::debug!("device: {text}"),
            },
            Message::Chatter(text) => {
                self.chatter += 1;
                if self.chatter <= CHATTER_PER_PERIOD {
                    log::info!("device says: {}", text.trim());
                }
            }
            Message::Problem(p) => {
                let kind = problem_kind(p);
                if !self.seen_kinds.insert(kind, true).unwrap_or(false) {
                    match p {
                        Problem::Parse(why) => log::warn!("decoder: first {kind}: {why}"),
                        _ => log::warn!("decoder: first {kind}"),
                    }
                } else {
                    *self.problems.entry(kind).or_default() += 1;
                }
            }
            Message::DmpInitFailed { text, .. } => {
                log::error!(
                    "device: {} — it will send no data: check wiring and power, then reset it",
                    text.trim()
                );
            }
            Message::Locked(p) => log::info!("protocol: locked on {p}"),
            Message::Notice(text) => log::warn!("decoder: {text}"),
            // Wireless board messages are not shown yet (decoded only).
            Message::Sample(_)
            | Message::Pong { .. }
            | Message::BoardStatus(_)
            | Message::Forwarded(_) => {}
        }
    }

    /// Log a board appearing, going, coming back, restarting, moving or clashing.
    fn on_boards(&mut self, r: &crate::acquisition::boards::BoardsReport) {
        for b in &r.boards {
            let state = b.state.name();
            let now = (state, b.reboots, b.conflicts.clone());
            let Some(before) = self.boards.insert(b.name.clone(), now.clone()) else {
                let sensors: Vec<String> = b.sensors.iter().map(u8::to_string).collect();
                match &b.moved_from {
                    Some(from) => log::info!("board {} (moved from {from})", b.name),
                    None => log::info!("board {}: sensors [{}]", b.name, sensors.join(", ")),
                }
                continue;
            };
            if before.0 != state {
                log::info!("board {}: {state}", b.name);
            }
            if before.1 != b.reboots {
                log::warn!("board {} restarted", b.name);
            }
        }
        for c in &r.conflicts {
            let key = format!("conflict {} {}", c.sensor, c.ignored);
            if self.boards.insert(key, ("", 0, Vec::new())).is_none() {
                log::error!("{c}");
            }
        }
    }

    fn flush_if_due(&mut self, now_s: f64) {
        if now_s - self.period_start_s < SUMMARY_PERIOD_S {
            return;
        }
        for (kind, n) in std::mem::take(&mut self.problems) {
            log::warn!("decoder: {n} more {kind}(s) in the last {SUMMARY_PERIOD_S:.0} s");
        }
        if self.chatter > CHATTER_PER_PERIOD {
            log::info!(
                "device: {} more text line(s) not shown",
                self.chatter - CHATTER_PER_PERIOD
            );
        }
        self.chatter = 0;
        self.period_start_s = now_s;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_burst_of_problems_is_summarised_not_flooded() {
        let mut log = EventLog::default();
        for i in 0..1000 {
            log.on_event(
                &Event::Device(Message::Problem(Problem::Crc)),
                f64::from(i) * 0.001,
            );
        }
        assert_eq!(log.seen_kinds.len(), 1);
        assert_eq!(log.problems.get("CRC error"), Some(&999));
        log.on_event(&Event::Link(LinkState::Connecting), 5.0);
        assert!(log.problems.is_empty(), "flushed as one summary line");
    }
}
