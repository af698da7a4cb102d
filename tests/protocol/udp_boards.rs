//! Wireless boards through the board layer, in-process on injected time (the simulated boards,
//! the UDP wrapping, the real decoder chain and engine: `engine::harness_udp`): two boards with
//! 200 ppm between their clocks and 5 ms of arrival jitter map samples taken at the same instant
//! to the same session time within 1 ms; a ledger of dropped, duplicated and swapped datagrams
//! is exactly what the counters say (a dropped datagram is loss, per board and per sensor; a
//! duplicate or a reorder is not); a reboot, an address change and a sensor id sent by two
//! boards are each handled and shown; a dongle's boards are kept out by the allow-list.

use armcap::acquisition::ChunkDecoder;
use armcap::acquisition::Decoded;
use armcap::acquisition::allow::AllowList;
use armcap::acquisition::boards::{BoardSettings, BoardState};
use armcap::config::Config;
use armcap::engine::EngineOptions;
use armcap::engine::harness_udp::{UdpHarness, board_addr};
use armcap::protocol::frame::{
    BoardTag, FrameDecoder, RawSampleFrame, decode_frame, encode_forward, encode_sample,
    frame_bytes, msg,
};
use armcap::sim::boards::{BoardsSettings, Datagram, NetFaults};

/// Largest difference between two boards' session times for one instant, s (the issue's).
const SAME_INSTANT_S: f64 = 0.001;

fn cfg() -> Config {
    let mut c = Config::default();
    c.calibration.countdown_s = 1.0;
    c
}

fn harness(boards: &BoardsSettings) -> UdpHarness {
    UdpHarness::new(&cfg(), EngineOptions::default(), boards)
}

/// Board `i`'s entry in the report.
fn board(
    r: &armcap::acquisition::boards::BoardsReport,
    i: usize,
) -> &armcap::acquisition::boards::BoardReport {
    let name = board_addr(i).to_string();
    r.boards
        .iter()
        .find(|b| b.name == name)
        .expect("board reported")
}

/// Per board, (true instant, mapped − true) of every sample after `from_s`.
fn errors(h: &mut UdpHarness, from_s: f64) -> Vec<Vec<(f64, f64)>> {
    let mut per = vec![Vec::new(); h.boards.len()];
    for (b, _, mapped, us) in h.take_log() {
        let Some(t) = h.boards.true_time_s(b, us) else {
            continue;
        };
        if t > from_s {
            per[b].push((t, mapped - t));
        }
    }
    per
}

#[test]
fn two_boards_200_ppm_apart_with_5_ms_jitter_agree_within_1_ms() {
    let settings = BoardsSettings {
        groups: vec![vec![0], vec![1, 2]],
        skew_ppm: vec![100.0, -100.0],
        net: NetFaults {
            jitter_s: 0.005,
            ..NetFaults::default()
        },
        seed: 11,
        ..BoardsSettings::default()
    };
    let mut h = harness(&settings).keep_log();
    h.run_until(90.0, 0.005);
    let per = errors(&mut h, 10.0);
    let (a, b) = (&per[0], &per[1]);
    assert!(a.len() > 7000 && b.len() > 14000, "{} {}", a.len(), b.len());
    // Each of board A's instants against board B's nearest one (within one sample period).
    let mut worst = 0.0_f64;
    let mut compared = 0;
    for &(t, ea) in a {
        let i = b.partition_point(|(tb, _)| *tb < t);
        let near = [i.checked_sub(1), Some(i)]
            .into_iter()
            .flatten()
            .filter_map(|k| b.get(k))
            .filter(|(tb, _)| (tb - t).abs() < 0.01);
        for &(_, eb) in near {
            worst = worst.max((ea - eb).abs());
            compared += 1;
        }
    }
    let spread = |v: &[(f64, f64)]| {
        let lo = v.iter().map(|x| x.1).fold(f64::INFINITY, f64::min);
        let hi = v.iter().map(|x| x.1).fold(f64::NEG_INFINITY, f64::max);
        (lo * 1e3, hi * 1e3)
    };
    let report = h.chunks().boards(h.now_s).expect("boards");
    let drift: Vec<Option<f64>> = report.boards.iter().map(|b| b.drift_ppm).collect();
    println!(
        "clock alignment: worst |A − B| {:.3} ms over {compared} pairs; mapped − true: A {:?} ms, \
         B {:?} ms; fitted drift {drift:?} ppm",
        worst * 1e3,
        spread(a),
        spread(b)
    );
    assert!(compared > 7000, "{compared}");
    assert!(worst < SAME_INSTANT_S, "worst {:.3} ms", worst * 1e3);
    // The fit found the skews: A's crystal is 100 ppm fast, B's 100 ppm slow.
    let d = |i: usize| board(&report, i).drift_ppm.expect("drift fitted");
    assert!(
        (d(0) - 100.0).abs() < 15.0 && (d(1) + 100.0).abs() < 15.0,
        "{drift:?}"
    );
    assert!(
        report.boards.iter().all(|b| b.rtt_ms.is_some()),
        "PONGs came"
    );
}

/// Board frames of `d` with their link_seq (the wire link_seq of every frame).
fn link_seqs(d: &Datagram) -> Vec<(u8, u16)> {
    d.bytes
        .split(|b| *b == 0)
        .filter(|c| !c.is_empty())
        .filter_map(|c| decode_frame(c).ok())
        .map(|f| (f.msg_type, f.link_seq))
        .collect()
}

fn samples_of(d: &Datagram) -> Vec<u8> {
    d.bytes
        .split(|b| *b == 0)
        .filter(|c| !c.is_empty())
        .filter_map(|c| decode_frame(c).ok())
        .filter(|f| f.msg_type == msg::SAMPLE)
        .filter_map(|f| f.payload.first().copied())
        .collect()
}

#[test]
fn dropped_datagrams_are_loss_and_duplicates_and_reorders_are_not() {
    let settings = BoardsSettings {
        groups: vec![vec![0], vec![1, 2]],
        ..BoardsSettings::default()
    };
    let mut h = harness(&settings);
    // (board, lost frames, duplicated frames, reordered frames), lost samples per sensor.
    let mut lost = [0u64; 2];
    let mut dups = [0u64; 2];
    let mut swapped = [0u64; 2];
    let mut lost_samples = [0u64; 3];
    let mut held: Option<Datagram> = None;
    let mut k = 0u64;
    while h.now_s < 20.0 {
        let mut out = Vec::new();
        h.boards.advance(0.01, &mut out);
        h.now_s = h.boards.time_s();
        // Faults only where a later datagram of the same board shows them.
        let faulty = (1.0..19.0).contains(&h.now_s);
        for d in out {
            k += 1;
            let frames = link_seqs(&d).len() as u64;
            if faulty && k % 17 == 0 {
                lost[d.board] += frames;
                for id in samples_of(&d) {
                    lost_samples[usize::from(id)] += 1;
                }
                continue; // dropped on the way
            }
            if faulty && k % 23 == 0 && held.is_none() {
                swapped[d.board] += frames;
                held = Some(d); // overtaken by the next one of any board
                continue;
            }
            h.datagram(d.board, h.now_s, &d.bytes);
            if faulty && k % 29 == 0 {
                dups[d.board] += frames;
                h.datagram(d.board, h.now_s, &d.bytes);
            }
            if let Some(late) = held.take_if(|l| l.board == d.board) {
                h.datagram(late.board, h.now_s, &late.bytes);
            }
        }
        h.end_frame();
    }
    assert!(held.is_none(), "every held datagram was delivered late");
    let report = h.chunks().boards(h.now_s).expect("boards");
    for i in 0..2 {
        let b = board(&report, i);
        println!(
            "board {}: lost {} (ledger {}), duplicates {} ({}), reordered {} ({})",
            b.name, b.lost_frames, lost[i], b.duplicates, dups[i], b.reordered, swapped[i]
        );
        assert_eq!(b.lost_frames, lost[i], "{}: lost frames", b.name);
        assert_eq!(b.duplicates, dups[i], "{}: duplicates", b.name);
        assert_eq!(b.reordered, swapped[i], "{}: reordered", b.name);
    }
    let status = h.engine.status(h.now_s);
    for s in status.sensors.values() {
        println!(
            "sensor {}: lost {} (ledger {})",
            s.id,
            s.lost,
            lost_samples[usize::from(s.id)]
        );
        assert_eq!(s.lost, lost_samples[usize::from(s.id)], "sensor {}", s.id);
    }
    assert_eq!(status.link.boards.len(), 2);
    let in_status = status
        .link
        .boards
        .iter()
        .find(|b| b.name == board(&report, 0).name);
    assert_eq!(
        in_status.map(|b| b.lost_frames),
        Some(lost[0]),
        "the status says so"
    );
}

#[test]
fn a_reboot_restarts_the_board_without_counting_loss() {
    let settings = BoardsSettings {
        groups: vec![vec![0], vec![1, 2]],
        reboot: Some((1, 6.0)),
        ..BoardsSettings::default()
    };
    let mut h = harness(&settings);
    h.run_until(12.0, 0.01);
    let report = h.chunks().boards(h.now_s).expect("boards");
    let b = board(&report, 1);
    assert_eq!(b.reboots, 1, "{b:?}");
    assert_eq!(b.lost_frames, 0, "a reboot is not loss");
    assert!(b.since_reboot_s.is_some_and(|s| (5.0..6.5).contains(&s)));
    assert_eq!(board(&report, 0).reboots, 0);
    let status = h.engine.status(h.now_s);
    for s in status.sensors.values() {
        assert_eq!(
            s.lost, 0,
            "sensor {}: the restart's sequences are not loss",
            s.id
        );
        assert_eq!(s.state.name(), "ok", "sensor {} streams again", s.id);
    }
    let rebooted = status.link.boards.iter().find(|v| v.name == b.name);
    assert_eq!(rebooted.map(|v| v.reboots), Some(1));
}

#[test]
fn a_board_that_comes_back_from_another_address_moves_its_sensors() {
    let settings = BoardsSettings {
        groups: vec![vec![0], vec![1, 2]],
        ..BoardsSettings::default()
    };
    let mut h = harness(&settings);
    h.run_until(4.0, 0.01);
    // Board 0 is off the network for a second, then rejoins with another address (a new DHCP
    // lease): its first datagram is a HELLO, as after every reconnect.
    let mut off = Vec::new();
    while h.now_s < 5.0 {
        h.boards.advance(0.01, &mut off);
        h.now_s = h.boards.time_s();
        for d in off.drain(..).filter(|d| d.board == 1) {
            h.datagram(1, d.at_s, &d.bytes);
        }
        h.end_frame();
    }
    let mut hello = Vec::new();
    let mut req = Vec::new();
    armcap::protocol::frame::encode_command(
        0,
        &armcap::protocol::frame::Command::HelloReq,
        &mut req,
    );
    h.boards.receive(0, &req, &mut hello);
    let moved_to = 9; // 127.0.0.1:50009
    for d in hello {
        h.datagram(moved_to, h.now_s, &d.bytes);
    }
    let before = h
        .engine
        .status(h.now_s)
        .sensors
        .values()
        .next()
        .map(|s| s.samples);
    while h.now_s < 8.0 {
        let mut out = Vec::new();
        h.boards.advance(0.01, &mut out);
        h.now_s = h.boards.time_s();
        for d in out {
            let from = if d.board == 0 { moved_to } else { d.board };
            h.datagram(from, d.at_s, &d.bytes);
        }
        h.end_frame();
    }
    let report = h.chunks().boards(h.now_s).expect("boards");
    let old = report
        .boards
        .iter()
        .find(|b| b.name == board_addr(0).to_string())
        .expect("old");
    let new = report
        .boards
        .iter()
        .find(|b| b.name == board_addr(moved_to).to_string())
        .expect("new");
    assert_eq!(old.state, BoardState::Moved);
    assert_eq!(new.moved_from.as_deref(), Some(old.name.as_str()));
    assert!(report.conflicts.is_empty(), "{:?}", report.conflicts);
    assert_eq!(
        new.ignored_samples, 0,
        "nothing ignored: the HELLO moved the sensor"
    );
    let after = h
        .engine
        .status(h.now_s)
        .sensors
        .values()
        .next()
        .map(|s| s.samples);
    assert!(
        after > before.map(|n| n + 250),
        "{before:?} → {after:?}: sensor 0 streams on"
    );
}

#[test]
fn one_sensor_id_on_two_boards_is_a_named_conflict_not_a_merge() {
    let settings = BoardsSettings {
        groups: vec![vec![0, 1], vec![1, 2]],
        ..BoardsSettings::default()
    };
    let mut h = harness(&settings);
    h.run_until(5.0, 0.01);
    let report = h.chunks().boards(h.now_s).expect("boards");
    assert_eq!(report.conflicts.len(), 1, "{:?}", report.conflicts);
    let c = &report.conflicts[0];
    assert_eq!(c.sensor, 1);
    assert_ne!(c.used, c.ignored);
    assert!(report.boards.iter().all(|b| b.conflicts == [1]));
    let ignored: u64 = report.boards.iter().map(|b| b.ignored_samples).sum();
    assert!(
        (400..=520).contains(&ignored),
        "one board's sensor 1, ~100 Hz × 5 s: {ignored}"
    );
    let status = h.engine.status(h.now_s);
    let s1 = status
        .sensors
        .values()
        .find(|s| s.id == 1)
        .expect("sensor 1");
    assert!(s1.samples <= 520, "not merged: {} samples", s1.samples);
    assert!(
        status
            .warnings
            .iter()
            .any(|w| w.contains("sensor 1 is sent by two boards")),
        "{:?}",
        status.warnings
    );
}

/// A dongle's stream: board `tag`'s SAMPLE `k` of sensor `id` in a FORWARD numbered `k`.
fn forward(k: u16, tag: BoardTag, id: u8, out: &mut Vec<u8>) {
    let s = RawSampleFrame {
        sensor_id: id,
        sample_seq: k,
        t_us: 10_000 * u32::from(k),
        quat: Some([16384, 0, 0, 0]),
        ..RawSampleFrame::default()
    };
    let mut wire = Vec::new();
    encode_sample(k, &s, &mut wire);
    let f = decode_frame(&wire[..wire.len() - 1]).expect("frame");
    let inner = frame_bytes(f.msg_type, f.link_seq, &f.payload);
    encode_forward(k, tag, Some(-60), 5_000 * u32::from(k), &inner, out);
}

#[test]
fn a_dongles_boards_are_routed_and_the_allow_list_keeps_a_neighbour_out() {
    let ours = BoardTag([0x24, 0x6f, 0x28, 0, 0, 1]);
    let theirs = BoardTag([0x24, 0x6f, 0x28, 0, 0, 9]);
    let allow = AllowList::parse(&[ours.to_string()]).expect("allow");
    let mut chunks = ChunkDecoder::with_boards(
        Box::new(|| Box::new(FrameDecoder::new())),
        BoardSettings { allow },
    );
    let mut bytes = Vec::new();
    for k in 0..50u16 {
        forward(2 * k, ours, 1, &mut bytes);
        forward(2 * k + 1, theirs, 1, &mut bytes);
    }
    let mut out = Vec::new();
    chunks.feed(1.0, &bytes, &mut out);
    let samples = out
        .iter()
        .filter(|d| matches!(d, Decoded::Sample(..)))
        .count();
    assert_eq!(samples, 50, "only our board's");
    let r = chunks.boards(1.0).expect("boards");
    assert_eq!(r.not_allowed, 50);
    assert_eq!(r.boards.len(), 1);
    assert_eq!(r.boards[0].name, ours.to_string());
    assert_eq!(r.boards[0].rssi_dbm, Some(-60));
    // Host commands for a dongle's boards go out in a SEND_TO to all of them.
    let mut cue = Vec::new();
    armcap::protocol::frame::encode_cue(Some(armcap::calibration::Cue::TPose), &mut cue);
    let addressed = chunks.address(&cue);
    let f = decode_frame(&addressed[..addressed.len() - 1]).expect("frame");
    assert_eq!(f.msg_type, msg::SEND_TO);
    assert_eq!(&f.payload[2..8], &BoardTag::BROADCAST.0);
}
