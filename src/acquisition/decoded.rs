//! What the decoder chain yields: a timed sample or another message.
//!
//! Owns only that vocabulary, shared by the chain ([`super::ChunkDecoder`]) and the board layer
//! inside it ([`super::boards`]), so neither imports the other for it. Must not decode, time or
//! route anything.

use crate::protocol::{Message, Sample};

/// What one chunk decodes into.
#[derive(Clone, Debug, PartialEq)]
pub enum Decoded {
    /// A sample with its host time (device time mapped when the protocol has one).
    Sample(f64, Sample),
    /// Any other message (HELLO, STATUS, LOG, problems).
    Other(Message),
}
