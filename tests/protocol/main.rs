//! The decoders and parsers on bytes: the frame, teapot and text protocols and the `auto`
//! sniffer on byte literals and whole streams, wireless boards through the board layer
//! (`udp_boards`: clock fit, loss ledger, reboots, moves, conflicts), and the stress runs of every decoder and of the
//! config parser (`ARMCAP_STRESS_CASES` sets their cases per property: `cargo test --release
//! --test protocol stress_`). In-process and pure: no child process, no port, no shared file.

mod protocol_auto;
mod protocol_frame;
mod protocol_streams;
mod protocol_teapot;
mod protocol_text;
mod protocol_wireless;
mod stress_config;
mod stress_decoders;
mod udp_boards;
