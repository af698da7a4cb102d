//! `--protocol auto`: a [`Decoder`] that sniffs which wire format the stream speaks and locks on.
//!
//! Owns the choice only: every candidate is one of the real decoders fed the same bytes. While
//! sniffing, the bytes are buffered; on lock, the winner decodes the buffer from its first byte,
//! so no sample and no counter is lost to sniffing. If the locked decoder then understands
//! nothing for [`RESNIFF_BYTES`] (only problems, or no message at all), sniffing starts again;
//! counters stay cumulative. A lock that yields only chatter is not proof either (a teapot
//! decoder shows every text line as chatter): after [`PROBE_AFTER_BYTES`] without a good
//! message the other protocols are tried on the same bytes alongside it, and the first to win
//! clearly takes over. Every re-sniff is a [`Message::Notice`] that carries its running count
//! ([`AutoDecoder::resniffs`]). Must not touch I/O or clocks.

use super::{Decoder, DecoderOptions, LinkStats, Message, Protocol, decoder_with};

/// Candidates, in tie-break order.
const CANDIDATES: [Protocol; 3] = [Protocol::Frame, Protocol::Teapot, Protocol::Text];
/// Good messages (samples, device messages) a teapot or text candidate needs before it can win.
pub const LOCK_MIN_GOOD: u32 = 3;
/// The winner needs more than this many times the runner-up's good messages.
const LOCK_MARGIN: u32 = 2;
/// Bytes buffered at most; then the best candidate so far wins (with no good message anywhere,
/// the one with the fewest problems), so the buffer stays bounded.
pub const SNIFF_CAP: usize = 4096;
/// Bytes without a good message (only problems, or no message at all) after which a locked
/// decoder is dropped and sniffing starts again; doubled after every re-sniff that found
/// nothing better, up to [`RESNIFF_MAX_BYTES`] (a stream nothing decodes is tried again ever
/// more rarely, not every 4 kB), and back to this once something decodes.
pub const RESNIFF_BYTES: usize = 4096;
/// The longest quiet stretch the re-sniff backoff waits for (1 MiB: about 90 s of a 115 200
/// baud stream).
pub const RESNIFF_MAX_BYTES: usize = 1 << 20;
/// Bytes without a good message after which the other protocols are tried beside a locked
/// decoder that still yields chatter (a probe).
pub const PROBE_AFTER_BYTES: usize = 256;
/// Good messages a probe holds back at most while no candidate wins clearly; at the cap the
/// best candidate takes over, so the probe stays bounded.
const PROBE_HELD_CAP: usize = 64;

/// One trial decoder and its score.
struct Candidate {
    protocol: Protocol,
    decoder: Box<dyn Decoder>,
    good: u32,
    chatter: u32,
    /// Good messages held back while probing (delivered if this candidate takes over).
    held: Vec<Message>,
}

/// A candidate decoding `protocol` from its first byte.
fn candidate(protocol: Protocol, options: DecoderOptions) -> Candidate {
    Candidate {
        protocol,
        decoder: decoder_with(protocol, options),
        good: 0,
        chatter: 0,
        held: Vec::new(),
    }
}

/// The decoder locked onto and how long it has gone without a good message.
struct Lock {
    protocol: Protocol,
    decoder: Box<dyn Decoder>,
    quiet_bytes: usize,
    quiet_problems: u64,
    quiet_messages: u64,
    /// The other protocols, tried on the quiet bytes once they exceed [`PROBE_AFTER_BYTES`].
    probe: Vec<Candidate>,
}

/// Where the sniffer is.
enum State {
    /// Trying every candidate on the buffered bytes.
    Sniffing {
        buf: Vec<u8>,
        candidates: Vec<Candidate>,
        /// Chatter already passed on while sniffing (not repeated when the winner replays).
        shown: Vec<Message>,
    },
    /// Decoding with the winner.
    Locked(Lock),
}

/// The sniffing decoder behind `--protocol auto`.
pub struct AutoDecoder {
    options: DecoderOptions,
    state: State,
    retired: LinkStats,
    bytes: u64,
    resniffs: u64,
    /// Re-sniffs in a row with no good message since (the backoff's exponent).
    fruitless: u32,
    /// Bytes of the quiet stretches given up over.
    undecodable_bytes: u64,
    scratch: Vec<Message>,
}

impl std::fmt::Debug for AutoDecoder {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("AutoDecoder")
            .field("locked", &self.locked())
            .field("bytes", &self.bytes)
            .finish()
    }
}

fn sniffing(options: DecoderOptions) -> State {
    State::Sniffing {
        buf: Vec::with_capacity(SNIFF_CAP),
        candidates: CANDIDATES
            .iter()
            .map(|&protocol| candidate(protocol, options))
            .collect(),
        shown: Vec::new(),
    }
}

/// Text the operator should see before any protocol is known.
fn is_live_text(m: &Message) -> bool {
    matches!(m, Message::Chatter(_) | Message::DmpInitFailed { .. })
}

/// Good messages needed to lock: one CRC-checked frame is proof enough; a teapot packet (four
/// fixed bytes) or a text line is not.
fn lock_min_good(p: Protocol) -> u32 {
    match p {
        Protocol::Frame => 1,
        _ => LOCK_MIN_GOOD,
    }
}

/// The candidate to lock onto now, if any (`full`: the sniff buffer is at its cap).
fn winner(candidates: &[Candidate], full: bool) -> Option<Protocol> {
    let best = candidates
        .iter()
        .enumerate()
        .max_by_key(|(i, c)| (c.good, std::cmp::Reverse(*i)))?
        .1;
    let runner_up = candidates
        .iter()
        .filter(|c| c.protocol != best.protocol)
        .map(|c| c.good)
        .max()
        .unwrap_or(0);
    let clear = best.good >= lock_min_good(best.protocol) && best.good > LOCK_MARGIN * runner_up;
    if clear || (full && best.good > 0) {
        Some(best.protocol)
    } else if full {
        Some(least_troubled(candidates))
    } else {
        None
    }
}

/// With no good message at the buffer cap (garbage or chatter only): the candidate reporting
/// the fewest problems, then the most chatter, then the later one (text shows its chatter).
fn least_troubled(candidates: &[Candidate]) -> Protocol {
    candidates
        .iter()
        .max_by_key(|c| {
            let st = c.decoder.stats();
            let problems = st.crc_errors + st.framing_errors + st.parse_errors;
            (std::cmp::Reverse(problems), c.chatter)
        })
        .map_or(Protocol::Text, |c| c.protocol)
}

impl AutoDecoder {
    /// A sniffer whose candidates use `options`.
    pub fn new(options: DecoderOptions) -> Self {
        AutoDecoder {
            options,
            state: sniffing(options),
            retired: LinkStats::default(),
            bytes: 0,
            resniffs: 0,
            fruitless: 0,
            undecodable_bytes: 0,
            scratch: Vec::new(),
        }
    }

    /// How many times a lock was given up (sniffing again, or a probe taking over).
    pub fn resniffs(&self) -> u64 {
        self.resniffs
    }

    /// Quiet bytes after which a lock is given up now ([`RESNIFF_BYTES`], backed off).
    pub fn resniff_after_bytes(&self) -> usize {
        (RESNIFF_BYTES << self.fruitless.min(8)).min(RESNIFF_MAX_BYTES)
    }

    /// The protocol locked onto, if any.
    pub fn locked(&self) -> Option<Protocol> {
        match &self.state {
            State::Sniffing { .. } => None,
            State::Locked(lock) => Some(lock.protocol),
        }
    }

    fn feed_sniffing(&mut self, bytes: &[u8], out: &mut Vec<Message>) {
        let State::Sniffing {
            buf,
            candidates,
            shown,
        } = &mut self.state
        else {
            return;
        };
        buf.extend_from_slice(bytes);
        for c in candidates.iter_mut() {
            self.scratch.clear();
            c.decoder.feed(bytes, &mut self.scratch);
            c.good += self.scratch.iter().filter(|m| m.is_good()).count() as u32;
            c.chatter += self.scratch.iter().filter(|m| is_live_text(m)).count() as u32;
            if c.protocol == Protocol::Text {
                let live = self.scratch.iter().filter(|m| is_live_text(m)).cloned();
                let start = shown.len();
                shown.extend(live);
                out.extend_from_slice(&shown[start..]);
            }
        }
        if let Some(p) = winner(candidates, buf.len() >= SNIFF_CAP) {
            let buf = std::mem::take(buf);
            let shown = std::mem::take(shown);
            self.lock(p, &buf, shown, out);
        }
    }

    /// Switch to `protocol` and replay the sniffed bytes through it.
    fn lock(
        &mut self,
        protocol: Protocol,
        buf: &[u8],
        mut shown: Vec<Message>,
        out: &mut Vec<Message>,
    ) {
        let mut decoder = decoder_with(protocol, self.options);
        out.push(Message::Locked(protocol));
        self.scratch.clear();
        decoder.feed(buf, &mut self.scratch);
        for m in self.scratch.drain(..) {
            if let Some(i) = shown.iter().position(|s| *s == m) {
                shown.swap_remove(i);
            } else {
                out.push(m);
            }
        }
        self.state = State::Locked(Lock::new(protocol, decoder));
    }

    fn feed_locked(&mut self, bytes: &[u8], out: &mut Vec<Message>) {
        let State::Locked(lock) = &mut self.state else {
            return;
        };
        let start = out.len();
        lock.decoder.feed(bytes, out);
        let new = &out[start..];
        if new.iter().any(Message::is_good) {
            lock.understood();
            self.fruitless = 0;
            return;
        }
        lock.quiet_bytes += bytes.len();
        lock.quiet_messages += new.len() as u64;
        lock.quiet_problems += new
            .iter()
            .filter(|m| matches!(m, Message::Problem(_)))
            .count() as u64;
        if let Some(p) = lock.probe(bytes, self.options, &mut self.scratch) {
            self.take_over(p, out);
            return;
        }
        // Only problems, or nothing at all (bytes swallowed into a never-ending frame); a
        // stretch of chatter alone keeps the lock (and the probe) until a probe wins.
        let lock = match &self.state {
            State::Locked(lock) => lock,
            State::Sniffing { .. } => return,
        };
        if lock.quiet_bytes >= self.resniff_after_bytes()
            && (lock.quiet_problems > 0 || lock.quiet_messages == 0)
        {
            let quiet = lock.quiet_bytes;
            let protocol = lock.protocol;
            self.undecodable_bytes += quiet as u64;
            self.fruitless += 1;
            let text = format!(
                "{protocol}: nothing decodable in {quiet} bytes; sniffing again (next after {} \
                 quiet bytes; {} undecodable so far)",
                self.resniff_after_bytes(),
                self.undecodable_bytes
            );
            self.retire();
            out.push(Message::Notice(self.counted(text)));
            self.state = sniffing(self.options);
        }
    }

    /// Add the locked decoder's counters to the retired ones (bytes are counted here).
    fn retire(&mut self) {
        if let State::Locked(lock) = &self.state {
            let mut st = lock.decoder.stats();
            st.bytes = 0;
            self.retired = self.retired.plus(st);
        }
        self.resniffs += 1;
    }

    /// `text` with the running re-sniff count.
    fn counted(&self, text: String) -> String {
        format!("{text} (re-sniff {})", self.resniffs)
    }

    /// The probe candidate at `index` wins: it becomes the locked decoder and delivers the
    /// good messages it held back.
    fn take_over(&mut self, index: usize, out: &mut Vec<Message>) {
        let State::Locked(lock) = &mut self.state else {
            return;
        };
        let mut winner = lock.probe.swap_remove(index);
        let text = format!(
            "{}: only chatter in {} bytes; sniffing again: {} decodes the stream",
            lock.protocol, lock.quiet_bytes, winner.protocol
        );
        self.retire();
        out.push(Message::Notice(self.counted(text)));
        out.push(Message::Locked(winner.protocol));
        out.append(&mut winner.held);
        self.state = State::Locked(Lock::new(winner.protocol, winner.decoder));
    }
}

impl Lock {
    fn new(protocol: Protocol, decoder: Box<dyn Decoder>) -> Self {
        Lock {
            protocol,
            decoder,
            quiet_bytes: 0,
            quiet_problems: 0,
            quiet_messages: 0,
            probe: Vec::new(),
        }
    }

    /// A good message arrived: the lock is proven again; any probe is dropped.
    fn understood(&mut self) {
        self.quiet_bytes = 0;
        self.quiet_problems = 0;
        self.quiet_messages = 0;
        self.probe.clear();
    }

    /// Feed the quiet bytes to the other protocols (starting them once the quiet stretch
    /// passes [`PROBE_AFTER_BYTES`]); the index of a candidate that now wins, if any.
    fn probe(
        &mut self,
        bytes: &[u8],
        options: DecoderOptions,
        scratch: &mut Vec<Message>,
    ) -> Option<usize> {
        if self.probe.is_empty() {
            if self.quiet_bytes < PROBE_AFTER_BYTES {
                return None;
            }
            let others = CANDIDATES.iter().filter(|&&p| p != self.protocol);
            self.probe = others.map(|&p| candidate(p, options)).collect();
        }
        let mut held = 0;
        for c in &mut self.probe {
            scratch.clear();
            c.decoder.feed(bytes, scratch);
            // Good messages and problems are held: a winner delivers both, so what it counted
            // is exactly what was emitted (chatter is dropped: it counts nothing).
            let kept = scratch
                .drain(..)
                .filter(|m| m.is_good() || matches!(m, Message::Problem(_)));
            c.held.extend(kept);
            let good = c.held.iter().filter(|m| m.is_good()).count();
            c.good = u32::try_from(good).unwrap_or(u32::MAX);
            held += good;
        }
        let full = held >= PROBE_HELD_CAP;
        let best = winner(&self.probe, false).or_else(|| {
            let any_good = self.probe.iter().any(|c| c.good > 0);
            (full && any_good)
                .then(|| winner(&self.probe, true))
                .flatten()
        })?;
        self.probe.iter().position(|c| c.protocol == best)
    }
}

impl Decoder for AutoDecoder {
    fn feed(&mut self, bytes: &[u8], out: &mut Vec<Message>) {
        self.bytes += bytes.len() as u64;
        match self.state {
            State::Sniffing { .. } => self.feed_sniffing(bytes, out),
            State::Locked(_) => self.feed_locked(bytes, out),
        }
    }

    fn stats(&self) -> LinkStats {
        let current = match &self.state {
            State::Sniffing { .. } => LinkStats::default(),
            State::Locked(lock) => lock.decoder.stats(),
        };
        LinkStats {
            bytes: self.bytes,
            undecodable_bytes: self.undecodable_bytes,
            ..self.retired.plus(LinkStats {
                bytes: 0,
                ..current
            })
        }
    }

    fn protocol(&self) -> Protocol {
        match &self.state {
            State::Sniffing { .. } => Protocol::Auto,
            State::Locked(lock) => lock.decoder.protocol(),
        }
    }
}
