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
    /// A disconnect not logged yet: whether it is retried shows in the next event (the
    /// acquisition thread follows a permanent failure with `Stopped` at once).
    pending_disconnect: Option<String>,
    /// The reason of the last disconnect, for a verdict at the end ("never connected: …").
    last_disconnect: Option<String>,
    /// Decoder problems are not logged as they come: a replay says them once, at its end.
    problems_at_end: bool,
}

impl super::Engine {
    /// Why the source last disconnected or could not be opened, if it ever did.
    pub fn last_disconnect_reason(&self) -> Option<&str> {
        self.events_log.last_disconnect.as_deref()
    }

    /// Log no decoder problem as it comes (a replay: the recording's damage, said once by
    /// [`super::replay::Replayer`] when it ends, as `export` says it).
    pub fn log_decoder_problems_at_end(&mut self) {
        self.events_log.problems_at_end = true;
    }
}

/// One line for the decoder problems of a whole stream (`None` for a clean one).
pub fn problems_summary(s: &crate::protocol::LinkStats) -> Option<String> {
    let parts: Vec<String> = [
        (s.crc_errors, "CRC error(s)"),
        (s.framing_errors, "framing error(s)"),
        (s.parse_errors, "parse error(s)"),
        (s.lost_frames, "lost frame(s)"),
    ]
    .iter()
    .filter(|(n, _)| *n > 0)
    .map(|(n, what)| format!("{n} {what}"))
    .collect();
    (!parts.is_empty()).then(|| parts.join(", "))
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
        if let Some(reason) = self.pending_disconnect.take() {
            if matches!(ev, Event::Link(LinkState::Stopped)) {
                log::warn!("link: {reason}; stopped, not retried");
                return;
            }
            log::warn!("link: {reason} (retrying)");
        }
        match ev {
            Event::Link(LinkState::Connected { path }) => log::info!("link: connected to {path}"),
            Event::Link(LinkState::Disconnected { reason }) => {
                self.pending_disconnect = Some(reason.clone());
                self.last_disconnect = Some(reason.clone());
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
            Message::Problem(_) if self.problems_at_end => {}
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
