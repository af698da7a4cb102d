//! Benchmark: one TUI frame of the monitor (`ui::render` through `Terminal::draw` on a
//! `TestBackend`, so the buffer diff is included) at 80×24, 120×40 and 200×60.
//!
//! The `App` is built the way the snapshot tests build it: the simulator's wire bytes through
//! the real decoder and pipeline, guided calibration, then a moving arm. Two consecutive frames
//! (33 ms apart) alternate so every draw has a real diff, as on a live screen. Owns nothing in
//! the library; must not touch the terminal.

#[path = "../tests/support/harness.rs"]
#[allow(dead_code)] // the snapshot tests' harness; a bench uses part of it
mod common;

use std::time::Duration;

use armcap::app::App;
use armcap::config::Config;
use armcap::ui;
use common::Harness;
use criterion::{BenchmarkId, Criterion, criterion_group, criterion_main};
use ratatui::Terminal;
use ratatui::backend::TestBackend;

/// Terminal sizes measured (columns, rows): the smallest supported, the reference, the largest.
const SIZES: [(u16, u16); 3] = [(80, 24), (120, 40), (200, 60)];
/// Seconds of movement after calibration before the measured frames.
const MOVING_S: f64 = 8.0;
/// One frame at 30 fps, s.
const FRAME_S: f64 = 1.0 / 30.0;

/// Two consecutive frames of a calibrated, moving arm.
fn frames() -> [App; 2] {
    let mut h = Harness::new(&Config::default());
    h.run_until(1.0);
    let done = h.calibrate();
    h.run_until(done + MOVING_S);
    let first = h.app.clone();
    h.run_until(h.now_s + FRAME_S);
    [first, h.app.clone()]
}

fn bench_render(c: &mut Criterion) {
    let apps = frames();
    let mut g = c.benchmark_group("render_frame");
    for (w, h) in SIZES {
        let id = BenchmarkId::from_parameter(format!("{w}x{h}"));
        g.bench_function(id, |b| {
            let Ok(mut term) = Terminal::new(TestBackend::new(w, h));
            let mut i = 0usize;
            b.iter(|| {
                i += 1;
                let app = &apps[i % 2];
                let drawn = term.draw(|f| ui::render(f, app));
                std::hint::black_box(drawn.is_ok());
            });
        });
    }
    g.finish();
}

fn config() -> Criterion {
    Criterion::default()
        .warm_up_time(Duration::from_millis(500))
        .measurement_time(Duration::from_secs(2))
        .sample_size(30)
}

criterion_group! { name = benches; config = config(); targets = bench_render }
criterion_main!(benches);
