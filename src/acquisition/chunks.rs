//! Wire bytes → timed samples: the one decoder chain the acquisition thread, the recorder and
//! replay all use, so a recording's `samples.csv` and a replay of its `raw.bin` are exactly what
//! the live monitor decoded.
//!
//! Owns the pairing of a protocol [`Decoder`] with the device→host [`Timebase`] and the rule that
//! a (re)connection starts both fresh. Frames of several boards (a dongle's FORWARDs, armcap's
//! own UDP and extra-port envelopes) go through the [`BoardTable`]: per-board loss, clock fit,
//! sensor ownership. Must not do I/O or know where the bytes came from: the caller supplies
//! each chunk's receive time (the clock live, the recorded time in replay).

use super::DecoderFactory;
use super::boards::{BoardSettings, BoardTable, BoardsReport};
use super::decoded::Decoded;
use super::timebase::Timebase;
use crate::protocol::{Decoder, LinkStats, Message};

/// A protocol decoder and a device→host timebase, restarted together at each connection.
pub struct ChunkDecoder {
    factory: DecoderFactory,
    decoder: Box<dyn Decoder>,
    timebase: Timebase,
    msgs: Vec<Message>,
    boards: BoardTable,
}

impl std::fmt::Debug for ChunkDecoder {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("ChunkDecoder")
            .field("decoder", &self.decoder.protocol())
            .finish_non_exhaustive()
    }
}

impl ChunkDecoder {
    /// A decoder chain making fresh decoders with `factory` at each connection.
    pub fn new(factory: DecoderFactory) -> ChunkDecoder {
        ChunkDecoder::with_boards(factory, BoardSettings::default())
    }

    /// A decoder chain whose board layer takes frames only from the boards `boards` allows.
    pub fn with_boards(factory: DecoderFactory, boards: BoardSettings) -> ChunkDecoder {
        let decoder = factory();
        ChunkDecoder {
            factory,
            decoder,
            timebase: Timebase::new(),
            msgs: Vec::new(),
            boards: BoardTable::new(boards),
        }
    }

    /// The boards of this link at `now_s` (`None` until the link has carried a board's frame).
    pub fn boards(&self, now_s: f64) -> Option<BoardsReport> {
        self.boards.active().then(|| self.boards.report(now_s))
    }

    /// Host → device bytes due by `now_s` (PINGs to every board; see [`BoardTable::outgoing`]).
    pub fn outgoing(&mut self, now_s: f64, out: &mut Vec<u8>) {
        self.boards.outgoing(now_s, out);
    }

    /// Host → device frames addressed for this link ([`BoardTable::address`]).
    pub fn address(&mut self, bytes: &[u8]) -> Vec<u8> {
        self.boards.address(bytes)
    }

    /// The frame-protocol chain (armcap's own firmware and the simulator).
    pub fn frame() -> ChunkDecoder {
        ChunkDecoder::new(Box::new(|| {
            Box::new(crate::protocol::frame::FrameDecoder::new())
        }))
    }

    /// A new connection: fresh decoder and timebase. Returns the counters of the old decoder.
    pub fn restart(&mut self) -> LinkStats {
        let old = std::mem::replace(&mut self.decoder, (self.factory)());
        self.timebase.reset();
        self.boards.reset();
        old.stats()
    }

    /// Counters of the current decoder (since the last restart).
    pub fn stats(&self) -> LinkStats {
        self.decoder.stats()
    }

    /// Protocol name of the current decoder.
    pub fn protocol(&self) -> crate::protocol::Protocol {
        self.decoder.protocol()
    }

    /// Decode one chunk received at `t_s`, appending what it contains to `out`. An empty chunk
    /// marks a (re)connection, as `raw.bin` records one: decoding starts fresh there.
    pub fn feed(&mut self, t_s: f64, bytes: &[u8], out: &mut Vec<Decoded>) {
        if bytes.is_empty() {
            self.restart();
            return;
        }
        self.decoder.feed(bytes, &mut self.msgs);
        for m in self.msgs.drain(..) {
            match m {
                Message::Forwarded(f) => self.boards.on_forwarded(t_s, f, out),
                m if self.boards.active()
                    && !matches!(m, Message::Problem(_) | Message::Sample(_)) =>
                {
                    self.boards.on_receiver(t_s, m, out);
                }
                Message::Sample(s) => {
                    let t = match s.device_time_us {
                        Some(us) => self.timebase.map(us, t_s),
                        None => t_s,
                    };
                    out.push(Decoded::Sample(t, s));
                }
                other => out.push(Decoded::Other(other)),
            }
        }
    }
}
