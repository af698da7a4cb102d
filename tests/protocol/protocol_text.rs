//! Text decoder on byte literals: every data form, CR/LF/CRLF, over-long lines, NaN/inf/ovf,
//! start-up chatter of the stock sketches, the DMP failure line and garbage resync.

use armcap::protocol::text::{MAX_LINE, TextDecoder};
use armcap::protocol::{Decoder, LinkStats, Message, Problem, Sample};

fn decode(bytes: &[u8]) -> (Vec<Message>, LinkStats) {
    let mut d = TextDecoder::new();
    let mut out = Vec::new();
    d.feed(bytes, &mut out);
    (out, d.stats())
}

fn samples(out: &[Message]) -> Vec<Sample> {
    out.iter()
        .filter_map(|m| match m {
            Message::Sample(s) => Some(s.clone()),
            _ => None,
        })
        .collect()
}

fn chatter(out: &[Message]) -> Vec<String> {
    out.iter()
        .filter_map(|m| match m {
            Message::Chatter(t) => Some(t.clone()),
            _ => None,
        })
        .collect()
}

fn only_sample(bytes: &[u8]) -> Sample {
    let (out, _) = decode(bytes);
    let s = samples(&out);
    assert_eq!(s.len(), 1, "{out:?}");
    s[0].clone()
}

#[test]
fn readable_quat_forms() {
    let s = only_sample(b"quat\t0.98\t0.01\t-0.02\t0.19\r\n");
    assert_eq!(
        (s.sensor_id, s.quat_wxyz),
        (0, Some([0.98, 0.01, -0.02, 0.19]))
    );
    assert_eq!(only_sample(b"quat2\t1.00\t0.00\t0.00\t0.00\n").sensor_id, 2);
    assert_eq!(
        only_sample(b"1\tquat\t1.00\t0.00\t0.00\t0.00\n").sensor_id,
        1
    );
    let s = only_sample(b"2\t0.50\t0.50\t0.50\t0.50\n");
    assert_eq!((s.sensor_id, s.quat_wxyz), (2, Some([0.5; 4])));
    assert_eq!((s.seq, s.device_time_us), (None, None));
}

#[test]
fn readable_quat_warns_once_about_resolution() {
    let (out, _) = decode(b"quat\t1.00\t0.00\t0.00\t0.00\nquat\t1.00\t0.00\t0.00\t0.00\n");
    assert_eq!(
        out.iter()
            .filter(|m| matches!(m, Message::Notice(_)))
            .count(),
        1
    );
    assert_eq!(samples(&out).len(), 2);
}

#[test]
fn csv_quaternion_and_raw_nine_axis() {
    let s = only_sample(b"2,0.6,0,0.8,0\n");
    assert_eq!((s.sensor_id, s.quat_wxyz), (2, Some([0.6, 0.0, 0.8, 0.0])));
    let s = only_sample(b"1, 0.1,-0.2,0.3, 0,0,9.81, 20.5,-3,40\n");
    assert_eq!(s.sensor_id, 1);
    assert_eq!(s.gyro_radps, Some([0.1, -0.2, 0.3]));
    assert_eq!(s.accel_mps2, Some([0.0, 0.0, 9.81]));
    assert_eq!(s.mag_ut, Some([20.5, -3.0, 40.0]));
    assert_eq!(s.quat_wxyz, None);
}

#[test]
fn lf_crlf_and_bare_cr_end_lines_at_any_split() {
    let w = b"0,1,0,0,0\n1,1,0,0,0\r\n2,1,0,0,0\r3,1,0,0,0\r\r\n\n4,1,0,0,0\n";
    let (whole, st) = decode(w);
    let ids: Vec<u8> = samples(&whole).iter().map(|s| s.sensor_id).collect();
    assert_eq!(ids, vec![0, 1, 2, 3, 4]);
    assert_eq!(
        st,
        LinkStats {
            bytes: w.len() as u64,
            frames: 5,
            ..Default::default()
        }
    );
    for k in 0..=w.len() {
        let mut d = TextDecoder::new();
        let mut out = Vec::new();
        d.feed(&w[..k], &mut out);
        d.feed(&w[k..], &mut out);
        assert_eq!(out, whole, "split at {k}");
        assert_eq!(d.stats(), st);
    }
}

#[test]
fn over_long_line_is_one_framing_error_then_resync() {
    let mut w = vec![b'7'; MAX_LINE + 1];
    w.extend(b"\n0,1,0,0,0\n");
    let (out, st) = decode(&w);
    assert_eq!(out[0], Message::Problem(Problem::Framing));
    assert_eq!(samples(&out).len(), 1);
    assert_eq!((st.framing_errors, st.frames), (1, 1));
    // Exactly MAX_LINE bytes is still a line.
    let mut line = b"0,1,0,0,0".to_vec();
    line.resize(MAX_LINE, b' ');
    line.push(b'\n');
    let (_, st) = decode(&line);
    assert_eq!((st.framing_errors, st.frames), (0, 1));
}

#[test]
fn nan_inf_and_ovf_are_delivered_non_finite() {
    let s = only_sample(b"0,nan,0,0,0\n");
    assert!(s.quat_wxyz.expect("q")[0].is_nan());
    let s = only_sample(b"quat\tinf\t-inf\t0.00\tovf\n");
    let q = s.quat_wxyz.expect("q");
    assert!(q[0].is_infinite() && q[1] < 0.0 && q[3].is_infinite());
    let s = only_sample(b"0,NaN,0,0,0,0,0,0,0,0\n");
    assert!(s.gyro_radps.expect("g")[0].is_nan());
}

#[test]
fn malformed_data_lines_are_parse_errors() {
    let w = b"0,1,0,0\nquat\t1.00\t0.00\n0,1,x,0,0\n300,1,0,0,0\nquat\t1\t2\t3\tfoo\n";
    let (out, st) = decode(w);
    assert_eq!(
        (st.parse_errors, st.frames, st.framing_errors),
        (5, 0, 0),
        "{out:?}"
    );
}

#[test]
fn start_up_chatter_is_never_data() {
    let w = b"Initializing I2C devices...\r\nTesting device connections...\r\n\
MPU6050 connection successful\r\nSend any character to begin DMP programming and demo: \r\n\
Initializing DMP...\r\n>*****.....>......\r\n-2326.00,\t-1012.00,\t1300.00,\t40.00,\t-28.00,\t21.00\r\n\
ypr\t12.30\t-1.20\t0.50\r\neuler\t1\t2\t3\r\nareal\t1\t2\t3\r\naworld\t1\t2\t3\r\n\
a/g:\t-120\t40\t16300\t-3\t2\t1\r\nmag:\t10\t20\t30\r\nEnabling DMP...\r\n";
    let (out, st) = decode(w);
    assert!(samples(&out).is_empty(), "{out:?}");
    assert_eq!(chatter(&out).len(), 14);
    assert_eq!((st.frames, st.parse_errors, st.framing_errors), (0, 0, 0));
}

#[test]
fn progress_characters_glued_to_a_data_line() {
    let (out, st) = decode(b">......>......quat\t1.00\t0.00\t0.00\t0.00\r\n");
    assert_eq!(chatter(&out), vec![">......>......".to_string()]);
    assert_eq!(samples(&out).len(), 1);
    assert_eq!(st.frames, 1);
}

#[test]
fn dmp_failure_is_surfaced() {
    let (out, st) = decode(b"DMP Initialization failed (code 1)\r\n");
    assert_eq!(
        out,
        vec![Message::DmpInitFailed {
            code: Some(1),
            text: "DMP Initialization failed (code 1)".into()
        }]
    );
    assert_eq!(st.frames, 0);
}

#[test]
fn binary_garbage_glued_before_a_line_is_one_error_and_the_line_survives() {
    let mut w = b"0,1,0,0,0\n".to_vec();
    w.extend([0xFF, 0x00, 0x13, b'A', 0x80]);
    w.extend(b"1,1,0,0,0\n\x01\x02\n\x03\n2,1,0,0,0\n");
    let (out, st) = decode(&w);
    let ids: Vec<u8> = samples(&out).iter().map(|s| s.sensor_id).collect();
    assert_eq!(ids, vec![0, 1, 2]);
    assert_eq!((st.framing_errors, st.frames), (2, 3));
}

#[test]
fn utf8_banner_is_chatter() {
    let (out, st) = decode("Magnetometer in µT\n".as_bytes());
    assert_eq!(chatter(&out), vec!["Magnetometer in µT".to_string()]);
    assert_eq!(st.framing_errors, 0);
}
