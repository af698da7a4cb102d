//! Fuzz the UDP path with datagrams: the input is a run of records `sender, length, bytes`
//! from up to four senders, each wrapped as the UDP socket wraps a datagram and fed to the
//! decoder chain's board layer (per-board loss, clock fit, ownership), with the link's PINGs
//! and host-command addressing asked for between them; the raw bytes are also fed as a dongle's
//! serial stream. No panic, no hang, bounded tables, finite sample times, no more envelopes than
//! the datagram had delimiters.
#![no_main]

use std::net::{Ipv4Addr, SocketAddrV4};

use armcap::acquisition::boards::{BoardSettings, MAX_BOARDS};
use armcap::acquisition::Decoded;
use armcap::acquisition::udp::wrap_datagram;
use armcap::acquisition::{ChunkDecoder, clock_fit::stamp_of_session_s};
use armcap::protocol::frame::FrameDecoder;

fn chain() -> ChunkDecoder {
    ChunkDecoder::with_boards(
        Box::new(|| Box::new(FrameDecoder::new())),
        BoardSettings::default(),
    )
}

libfuzzer_sys::fuzz_target!(|data: &[u8]| {
    let (mut udp, mut dongle) = (chain(), chain());
    let (mut out, mut scratch, mut wrapped, mut due) = (Vec::new(), Vec::new(), Vec::new(), Vec::new());
    let (mut seq, mut t, mut rest) = (0u16, 0.0_f64, data);
    while let [sender, len, tail @ ..] = rest {
        let n = usize::from(*len).min(tail.len());
        let (datagram, next) = tail.split_at(n);
        rest = next;
        // Time moves on by the sender byte's high bits (0..63 ms); the sender is its low bits.
        t += f64::from(sender >> 2) * 1e-3;
        let from = SocketAddrV4::new(Ipv4Addr::LOCALHOST, 47_800 + u16::from(sender & 3));
        wrapped.clear();
        let w = wrap_datagram(from, stamp_of_session_s(t), datagram, seq, &mut scratch, &mut wrapped);
        seq = seq.wrapping_add(w.frames as u16);
        let delimiters = datagram.iter().filter(|b| **b == 0).count();
        assert!(w.frames as usize + w.bad as usize + w.too_long as usize <= delimiters);
        udp.feed(t, &wrapped, &mut out);
        dongle.feed(t, datagram, &mut out);
        for d in out.drain(..) {
            if let Decoded::Sample(ts, _) = d {
                assert!(ts.is_finite(), "sample time {ts}");
            }
        }
        due.clear();
        udp.outgoing(t, &mut due);
        dongle.outgoing(t, &mut due);
        let _ = dongle.address(datagram);
    }
    for c in [&udp, &dongle] {
        if let Some(r) = c.boards(t) {
            assert!(r.boards.len() <= MAX_BOARDS);
        }
    }
});
