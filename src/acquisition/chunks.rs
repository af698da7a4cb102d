//! Wire bytes → timed samples: the one decoder chain the acquisition thread, the recorder and
//! replay all use, so a recording's `samples.csv` and a replay of its `raw.bin` are exactly what
//! the live monitor decoded.
//!
//! Owns the pairing of a protocol [`Decoder`] with the device→host [`Timebase`] and the rule that
//! a (re)connection starts both fresh. Must not do I/O or know where the bytes came from: the
//! caller supplies each chunk's receive time (the clock live, the recorded time in replay).

use super::DecoderFactory;
use super::timebase::Timebase;
use crate::protocol::{Decoder, LinkStats, Message, Sample};

/// What one chunk decodes into.
#[derive(Clone, Debug, PartialEq)]
pub enum Decoded {
    /// A sample with its host time (device time mapped when the protocol has one).
    Sample(f64, Sample),
    /// Any other message (HELLO, STATUS, LOG, problems).
    Other(Message),
}

/// A protocol decoder and a device→host timebase, restarted together at each connection.
pub struct ChunkDecoder {
    factory: DecoderFactory,
    decoder: Box<dyn Decoder>,
    timebase: Timebase,
    msgs: Vec<Message>,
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
        let decoder = factory();
        ChunkDecoder {
            factory,
            decoder,
            timebase: Timebase::new(),
            msgs: Vec::new(),
        }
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
            out.push(match m {
                Message::Sample(s) => {
                    let t = match s.device_time_us {
                        Some(us) => self.timebase.map(us, t_s),
                        None => t_s,
                    };
                    Decoded::Sample(t, s)
                }
                other => Decoded::Other(other),
            });
        }
    }
}
