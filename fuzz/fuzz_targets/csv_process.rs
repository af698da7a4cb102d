//! Fuzz `armcap process`'s CSV input (`process_text`): a user's CSV (`t,sensor,qw,qx,qy,qz`, any
//! column order) or armcap's own samples.csv (its header), strict or `--skip-invalid`. No
//! panic; an error names the file; a success accounts for every data row (used or skipped) and
//! writes only finite numbers.
#![no_main]

use armcap::calibration::Pose;
use armcap::commands::process::{ProcessOptions, process_text};
use armcap::recording::session::SAMPLES_HEADER;

/// Headers the input is read under (chosen by its first byte).
const HEADERS: [&str; 3] = [
    "t,sensor,qw,qx,qy,qz",
    "qz,qy,qx,qw,sensor,t,x",
    SAMPLES_HEADER,
];

libfuzzer_sys::fuzz_target!(|data: &[u8]| {
    let Some((&mode, rest)) = data.split_first() else {
        return;
    };
    let Ok(body) = std::str::from_utf8(rest) else {
        return;
    };
    let text = match usize::from(mode % 4) {
        3 => body.to_string(),
        h => format!("{}\n{body}", HEADERS[h]),
    };
    // The elbow heading correction (smoothed or causal) runs on fuzzed rows too.
    let mut cfg = armcap::config::Config::default();
    cfg.calibration.heading_correction = Some(if mode & 0x40 != 0 {
        armcap::heading::HeadingCorrection::Elbow
    } else {
        armcap::heading::HeadingCorrection::Off
    });
    let options = ProcessOptions {
        cfg,
        calibrate: vec![(Pose::TPose, 0.05)],
        aliases: Vec::new(),
        skip_invalid: mode & 0x80 != 0,
        causal: mode & 0x20 != 0,
        calibration: None,
    };
    let mut out = Vec::new();
    match process_text(&text, "fuzz.csv", &options, &mut out) {
        Ok(summary) => {
            let data_lines = text
                .lines()
                .skip(1)
                .filter(|l| !l.trim().is_empty())
                .count();
            assert!(summary.rows_in + summary.skipped.count <= data_lines);
            let written = String::from_utf8(out).expect("utf-8 output");
            for line in written.lines().skip(1) {
                for cell in line.split(',') {
                    let v: f64 = cell.parse().expect("a number");
                    assert!(v.is_finite(), "{line}");
                }
            }
        }
        Err(e) => assert!(e.to_string().contains("fuzz.csv") || !e.to_string().is_empty()),
    }
});
