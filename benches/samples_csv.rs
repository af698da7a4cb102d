//! armcap's own `samples.csv` row reader against the `csv` crate with serde on the same rows
//! (issue: keep the own reader only if measured faster). Both produce the same typed row: time,
//! sensor name, quaternion, gyro, accel, mag, id, sequence, device time and flags; empty cells
//! are `None`. The rows are what the recorder writes (`format_sample_row`), board quaternions
//! and full raw channels.
//!
//! Run: `cargo bench --bench samples_csv`. Besides criterion's report it prints the median of
//! each reader over interleaved rounds in the same process and their ratio.

use std::hint::black_box;
use std::time::{Duration, Instant};

use armcap::protocol::{Sample, SampleFlags, Seq};
use armcap::recording::session::{SAMPLES_HEADER, format_sample_row, parse_sample_row};
use criterion::{Criterion, Throughput, criterion_group, criterion_main};

/// Rows per file (30 s of three sensors at 100 Hz).
const ROWS: usize = 9000;

fn file() -> String {
    let mut text = String::from(SAMPLES_HEADER);
    text.push('\n');
    let mut line = String::new();
    for i in 0..ROWS {
        let k = i as f64;
        let s = Sample {
            sensor_id: (i % 3) as u8,
            seq: Some(Seq {
                value: (i / 3) as u32 % 65536,
                modulus: 65536,
            }),
            device_time_us: Some(10_000 * (i / 3) as u32),
            quat_wxyz: Some([0.9 + k * 1e-6, 0.1, -0.2, 0.3 - k * 1e-7]),
            gyro_radps: (i % 2 == 0).then_some([0.01 * k.sin(), 0.02, -0.03]),
            accel_mps2: (i % 2 == 0).then_some([0.1, 9.8, -0.2]),
            mag_ut: None,
            flags: SampleFlags(0),
        };
        line.clear();
        let name = ["torso", "upper_arm", "forearm"][i % 3];
        format_sample_row(&mut line, 50.0 + k / 300.0, name, &s);
        text.push_str(&line);
    }
    text
}

/// One row as serde reads it (the same columns and types as `SampleRow`).
#[derive(serde::Deserialize)]
#[allow(dead_code)] // read to be measured, not used
struct Row {
    t: f64,
    sensor: String,
    qw: Option<f64>,
    qx: Option<f64>,
    qy: Option<f64>,
    qz: Option<f64>,
    gx: Option<f64>,
    gy: Option<f64>,
    gz: Option<f64>,
    ax: Option<f64>,
    ay: Option<f64>,
    az: Option<f64>,
    mx: Option<f64>,
    my: Option<f64>,
    mz: Option<f64>,
    sensor_id: u8,
    seq: Option<u32>,
    seq_mod: Option<u32>,
    device_us: Option<u32>,
    flags: Option<u8>,
}

fn own(text: &str) -> usize {
    text.lines()
        .skip(1)
        .map(|l| parse_sample_row(black_box(l)).expect("row"))
        .filter(|r| r.sample.quat_wxyz.is_some())
        .count()
}

fn with_csv_crate(text: &str) -> usize {
    let mut r = csv::Reader::from_reader(text.as_bytes());
    r.deserialize::<Row>()
        .map(|row| row.expect("row"))
        .filter(|r| r.qw.is_some())
        .count()
}

/// Median seconds of `f` over `rounds`, interleaved by the caller.
fn median(v: &mut [f64]) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

fn readers(c: &mut Criterion) {
    let text = file();
    assert_eq!(own(&text), with_csv_crate(&text), "the readers agree");
    let mut g = c.benchmark_group("samples_csv");
    g.throughput(Throughput::Elements(ROWS as u64));
    g.bench_function("own reader", |b| b.iter(|| own(black_box(&text))));
    g.bench_function("csv crate + serde", |b| {
        b.iter(|| with_csv_crate(black_box(&text)))
    });
    g.finish();
    let (mut a, mut b) = (Vec::new(), Vec::new());
    for _ in 0..101 {
        let t = Instant::now();
        black_box(own(&text));
        a.push(t.elapsed().as_secs_f64());
        let t = Instant::now();
        black_box(with_csv_crate(&text));
        b.push(t.elapsed().as_secs_f64());
    }
    let (ma, mb) = (median(&mut a), median(&mut b));
    println!(
        "samples.csv, {ROWS} rows: own reader {:.2} ms ({:.0} ns/row), csv crate + serde {:.2} ms \
         ({:.0} ns/row); own / csv = {:.2}",
        ma * 1e3,
        ma * 1e9 / ROWS as f64,
        mb * 1e3,
        mb * 1e9 / ROWS as f64,
        ma / mb
    );
}

criterion_group! {
    name = benches;
    config = Criterion::default().measurement_time(Duration::from_secs(3));
    targets = readers
}
criterion_main!(benches);
