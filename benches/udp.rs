//! What the UDP path costs: one second of five wireless boards at 200 Hz each (one SAMPLE with
//! every field per datagram, HELLO, STATUS and BOARD_STATUS as the firmware sends them) through
//! what armcap does with a datagram after the kernel hands it over — the intake's checks and
//! wrapping (`wrap_datagram`), the bounded queue to the acquisition thread, and the decoder chain
//! with its board layer (per-board loss, clock fit, ownership, PINGs) — against the baseline in
//! the same process: the same 1 000 samples/s as one wired board's serial stream through the
//! decoder chain. `socket_loopback_1000` is the kernel's part on this machine: 1 000 datagrams
//! sent and received on loopback.
//!
//! After criterion's groups it prints medians of its own repetitions and the share of one core
//! the UDP path adds: `cargo bench --bench udp`. Owns nothing in the library.

use std::hint::black_box;
use std::net::{Ipv4Addr, SocketAddrV4, UdpSocket};
use std::time::{Duration, Instant};

use armcap::acquisition::boards::BoardSettings;
use armcap::acquisition::clock_fit::stamp_of_session_s;
use armcap::acquisition::udp::wrap_datagram;
use armcap::acquisition::{ChunkDecoder, Decoded};
use armcap::protocol::frame::{
    self, BoardLink, BoardStatus, FrameDecoder, RawSampleFrame, encode_board_status,
};
use armcap::protocol::{DeviceInfo, DeviceStatus, SensorInfo, SensorStatus};
use criterion::{Criterion, Throughput, criterion_group, criterion_main};

/// Boards, one sensor each.
const BOARDS: u8 = 5;
/// Samples per second per board.
const RATE_HZ: u32 = 200;
/// Serial reads of the baseline: one every this many samples (5 ms at 1 000 samples/s).
const SAMPLES_PER_READ: usize = 5;
/// Repetitions of the printed summary.
const REPEATS: usize = 15;

/// One second of the five boards: (board, arrival s, datagram).
fn datagrams() -> Vec<(u8, f64, Vec<u8>)> {
    let mut out = Vec::new();
    let mut seqs = [0u16; BOARDS as usize];
    for b in 0..BOARDS {
        let mut d = Vec::new();
        let info = DeviceInfo {
            firmware: "armcap-esp32 0.1.0".into(),
            sensors: vec![SensorInfo {
                id: b,
                imu: 1,
                mag: 1,
                rate_hz: RATE_HZ as u16,
                accel_lsb_per_g: 16384.0,
                gyro_lsb_per_dps: 16.4,
                mag_lsb_per_gauss: 1090.0,
                lpf_cutoff_hz: 0.0,
                slot: None,
            }],
        };
        frame::encode_hello(seqs[usize::from(b)], &info, &mut d);
        seqs[usize::from(b)] += 1;
        out.push((b, 0.0, d));
    }
    for k in 0..RATE_HZ {
        for b in 0..BOARDS {
            let t = f64::from(k) / f64::from(RATE_HZ) + f64::from(b) * 1e-4;
            let v = (k % 3000) as i16;
            let s = RawSampleFrame {
                sensor_id: b,
                sample_seq: k as u16,
                t_us: 7_000_000 + (t * 1e6) as u32,
                quat: Some([16384 - v, v, -v, 7]),
                accel: Some([v, 2 * v, 16384]),
                gyro: Some([-v, 3, v]),
                mag: Some([200, -v, 400]),
                ..RawSampleFrame::default()
            };
            let seq = &mut seqs[usize::from(b)];
            let mut d = Vec::new();
            frame::encode_sample(*seq, &s, &mut d);
            *seq += 1;
            if k % RATE_HZ == RATE_HZ / 2 {
                let st = DeviceStatus {
                    sensors: vec![SensorStatus {
                        id: b,
                        state: 3,
                        err: 0,
                        fifo_overflows: 0,
                        i2c_errors: 0,
                    }],
                    uptime_ms: 500,
                };
                frame::encode_status(*seq, &st, &mut d);
                *seq += 1;
                let bs = BoardStatus {
                    link: BoardLink::WifiUdp,
                    battery_mv: Some(3900),
                    rssi_dbm: Some(-55),
                    channel: Some(6),
                    reconnects: 0,
                    uptime_ms: 500,
                    dropped_frames: 0,
                };
                encode_board_status(*seq, &bs, &mut d);
                *seq += 1;
            }
            out.push((b, t + 0.002, d));
        }
    }
    out
}

/// The same samples as one wired board's serial stream, in 5 ms reads: (read s, bytes).
fn serial_reads(datagrams: &[(u8, f64, Vec<u8>)]) -> Vec<(f64, Vec<u8>)> {
    let mut dec = Vec::new();
    let mut stream = Vec::new();
    let mut seq = 0u16;
    for (_, _, d) in datagrams {
        for enc in d.split(|b| *b == 0).filter(|c| !c.is_empty()) {
            if frame::decode_frame_into(enc, &mut dec).is_ok() {
                frame::encode_frame(dec[1], seq, &dec[4..dec.len() - 2], &mut stream);
                seq = seq.wrapping_add(1);
            }
        }
    }
    let per_read = stream.len() / (datagrams.len() / SAMPLES_PER_READ).max(1);
    stream
        .chunks(per_read.max(1))
        .enumerate()
        .map(|(i, c)| (i as f64 * 0.005, c.to_vec()))
        .collect()
}

fn chain() -> ChunkDecoder {
    ChunkDecoder::with_boards(
        Box::new(|| Box::new(FrameDecoder::new())),
        BoardSettings::default(),
    )
}

/// The baseline: decode one second of the serial stream.
fn run_serial(reads: &[(f64, Vec<u8>)]) -> usize {
    let mut c = ChunkDecoder::frame();
    let mut out = Vec::new();
    let mut n = 0;
    for (t, bytes) in reads {
        c.feed(*t, bytes, &mut out);
        n += samples(&mut out);
    }
    n
}

/// Samples among `out` (cleared).
fn samples(out: &mut Vec<Decoded>) -> usize {
    let n = out
        .iter()
        .filter(|d| matches!(d, Decoded::Sample(..)))
        .count();
    out.clear();
    n
}

/// The UDP path: every datagram wrapped, queued and dequeued, decoded through the board
/// layer; the PINGs due asked for every 5 ms.
fn run_udp(datagrams: &[(u8, f64, Vec<u8>)]) -> usize {
    let (tx, rx) = std::sync::mpsc::sync_channel::<Vec<u8>>(512);
    let mut c = chain();
    let (mut out, mut scratch, mut due) = (Vec::new(), Vec::new(), Vec::new());
    let (mut seq, mut n, mut next_ping) = (0u16, 0usize, 0.0);
    for (b, t, d) in datagrams {
        let from = SocketAddrV4::new(Ipv4Addr::new(192, 168, 1, 20 + b), 47_800);
        let mut wrapped = Vec::with_capacity(d.len() + 32);
        let w = wrap_datagram(
            from,
            stamp_of_session_s(*t),
            d,
            seq,
            &mut scratch,
            &mut wrapped,
        );
        seq = seq.wrapping_add(w.frames as u16);
        let _ = tx.try_send(wrapped);
        if let Ok(bytes) = rx.try_recv() {
            c.feed(*t, &bytes, &mut out);
            n += samples(&mut out);
        }
        if *t >= next_ping {
            next_ping = t + 0.005;
            due.clear();
            c.outgoing(*t, &mut due);
        }
    }
    n
}

/// The kernel's part: 1 000 datagrams of this size sent and received on loopback.
fn run_socket(datagrams: &[(u8, f64, Vec<u8>)], rx: &UdpSocket, tx: &UdpSocket) -> usize {
    let to = rx.local_addr().expect("addr");
    let mut buf = [0u8; 2048];
    let mut n = 0;
    for (_, _, d) in datagrams.iter().take(1000) {
        if tx.send_to(d, to).is_ok() && rx.recv_from(&mut buf).is_ok() {
            n += 1;
        }
    }
    n
}

fn timed(mut f: impl FnMut() -> usize, iters: u64) -> Duration {
    let t = Instant::now();
    for _ in 0..iters {
        black_box(f());
    }
    t.elapsed()
}

fn median(mut f: impl FnMut() -> usize) -> Duration {
    let mut v: Vec<Duration> = (0..REPEATS).map(|_| timed(&mut f, 1)).collect();
    v.sort_unstable();
    v[v.len() / 2]
}

fn sockets() -> (UdpSocket, UdpSocket) {
    let rx = UdpSocket::bind("127.0.0.1:0").expect("bind");
    let tx = UdpSocket::bind("127.0.0.1:0").expect("bind");
    rx.set_read_timeout(Some(Duration::from_secs(1)))
        .expect("timeout");
    (rx, tx)
}

fn udp_path(c: &mut Criterion) {
    let grams = datagrams();
    let reads = serial_reads(&grams);
    let mut g = c.benchmark_group("udp_path");
    g.throughput(Throughput::Elements(u64::from(BOARDS) * u64::from(RATE_HZ)));
    g.bench_function("serial_baseline_1s", |b| {
        b.iter_custom(|n| timed(|| run_serial(&reads), n))
    });
    g.bench_function("udp_5x200Hz_1s", |b| {
        b.iter_custom(|n| timed(|| run_udp(&grams), n))
    });
    let (rx, tx) = sockets();
    g.bench_function("socket_loopback_1000", |b| {
        b.iter_custom(|n| timed(|| run_socket(&grams, &rx, &tx), n))
    });
    g.finish();
    summary(&grams, &reads, &rx, &tx);
}

/// Medians of this process's own repetitions, and the share of a core the UDP path adds.
fn summary(grams: &[(u8, f64, Vec<u8>)], reads: &[(f64, Vec<u8>)], rx: &UdpSocket, tx: &UdpSocket) {
    assert_eq!(
        run_serial(reads),
        run_udp(grams),
        "both paths decode everything"
    );
    let serial = median(|| run_serial(reads));
    let udp = median(|| run_udp(grams));
    let socket = median(|| run_socket(grams, rx, tx));
    let added = udp.saturating_sub(serial);
    let pct = |d: Duration| 100.0 * d.as_secs_f64();
    println!(
        "udp_path medians over {REPEATS} runs, per second of {BOARDS} boards × {RATE_HZ} Hz: \
         serial baseline {serial:?}, UDP path {udp:?}: the UDP path adds {added:?} = {:.3} % of \
         one core (the kernel's send + receive of 1 000 loopback datagrams: {socket:?} = {:.3} %)",
        pct(added),
        pct(socket)
    );
}

fn config() -> Criterion {
    Criterion::default()
        .warm_up_time(Duration::from_millis(500))
        .measurement_time(Duration::from_secs(2))
        .sample_size(20)
}

criterion_group! { name = benches; config = config(); targets = udp_path }
criterion_main!(benches);
