//! Why `t` asks first with independent headings, measured: over one loop of the simulated
//! subject's script, a T-pose-only calibration is tens of degrees off when every sensor keeps
//! its own heading (board DMP), and within a few degrees when the headings are shared (host
//! 9-axis fusion). The numbers back the README's advice on `t`.

use armcap::calibration::HeadingMode;
use armcap::config::Config;
use armcap::fusion::Mode;
use armcap::pipeline::CalibrationRequest;

use crate::support::harness::Harness;

/// One loop of the simulated subject's script, s.
const SCRIPT_S: f64 = 33.0;
/// Simulated time between two comparisons with the truth, s.
const SAMPLE_S: f64 = 0.1;
/// Give up waiting for a calibration after this much simulated time, s.
const CALIBRATION_TIMEOUT_S: f64 = 60.0;

/// Median and largest |measured − truth| of each angle over one script loop after calibrating
/// with `req`, degrees (undefined angles skipped; differences wrapped to ±180°).
fn errors(cfg: &Config, req: CalibrationRequest) -> ([f64; 5], [f64; 5]) {
    let mut h = Harness::new(cfg);
    h.run_until(1.0);
    let before = h.engine().calibration_changes();
    h.request(req);
    let deadline = h.now_s + CALIBRATION_TIMEOUT_S;
    while h.engine().calibration_changes() == before {
        assert!(h.now_s < deadline, "{req:?} never finished");
        let t = h.now_s + SAMPLE_S;
        h.run_until(t);
    }
    let end = h.now_s + SCRIPT_S;
    let mut errs: [Vec<f64>; 5] = Default::default();
    while h.now_s < end {
        let t = h.now_s + SAMPLE_S;
        h.run_until(t);
        let (Some(a), Some(truth)) = (&h.app.arm().angles, h.app.arm().truth) else {
            continue;
        };
        for (i, r) in a.readings.iter().enumerate().filter(|(_, r)| r.valid) {
            let d = (r.value_deg - truth[i]).rem_euclid(360.0);
            errs[i].push(d.min(360.0 - d));
        }
    }
    let median = std::array::from_fn(|i| {
        let v = &mut errs[i];
        assert!(!v.is_empty(), "no valid readings of angle {i}");
        v.sort_by(f64::total_cmp);
        v[v.len() / 2]
    });
    let max = std::array::from_fn(|i| errs[i].iter().copied().fold(0.0, f64::max));
    (median, max)
}

#[test]
fn a_tpose_alone_is_tens_of_degrees_off_with_independent_headings_and_fine_with_shared_ones() {
    let dmp = Config::default();
    assert_eq!(dmp.calibration.heading, HeadingMode::Independent);
    let (t_median, _) = errors(&dmp, CalibrationRequest::TPoseOnly);
    let (_, tn_max) = errors(&dmp, CalibrationRequest::Guided);
    println!("independent, T only: median {t_median:.1?}; T+N: max {tn_max:.1?}");
    assert!(
        t_median.iter().filter(|e| **e > 10.0).count() >= 3,
        "T-pose only with independent headings should be far off: {t_median:.1?}"
    );
    assert!(tn_max.iter().all(|e| *e < 5.0), "T+N: {tn_max:.1?}");

    let mut nine = Config::default();
    nine.calibration.heading = HeadingMode::Shared;
    for s in &mut nine.sensors {
        s.fusion = Mode::Host9d;
    }
    let (_, shared_max) = errors(&nine, CalibrationRequest::TPoseOnly);
    println!("shared (host 9D), T only: max {shared_max:.1?}");
    assert!(
        shared_max.iter().all(|e| *e < 5.0),
        "shared: {shared_max:.1?}"
    );
}

/// The header's first line at 120 columns.
fn header(h: &Harness) -> String {
    let mut t = ratatui::Terminal::new(ratatui::backend::TestBackend::new(120, 40)).expect("t");
    t.draw(|f| armcap::ui::render(f, &h.app)).expect("draw");
    let buf = t.backend().buffer().clone();
    (0..120).map(|x| buf[(x, 0)].symbol().to_string()).collect()
}

/// Run `req` to the end; true when it changed the calibration.
fn finish(h: &mut Harness, req: CalibrationRequest) -> bool {
    let before = h.engine().calibration_changes();
    let fx = h.sim.command(armcap::engine::EngineCommand::Calibrate(req));
    if matches!(fx.reply, Some(Err(_))) {
        return false;
    }
    let deadline = h.now_s + CALIBRATION_TIMEOUT_S;
    while h.engine().calibration_changes() == before {
        assert!(h.now_s < deadline, "{req:?} never finished");
        let t = h.now_s + SAMPLE_S;
        h.run_until(t);
    }
    true
}

#[test]
fn after_a_tpose_alone_with_independent_headings_the_screen_asks_for_c_and_h_is_refused() {
    // `h` re-solves the headings from a T-pose; with independent headings a T-pose cannot see
    // the arm sensors' headings, so following "press h" here would keep a wrong calibration.
    let mut h = Harness::new(&Config::default());
    h.run_until(1.0);
    assert!(finish(&mut h, CalibrationRequest::TPoseOnly));
    h.refresh();
    let now = h.now_s;
    let status = serde_json::to_value(h.engine().status(now)).expect("json");
    assert_eq!(
        status["calibration"]["headings_unobservable"], true,
        "{status}"
    );
    assert_eq!(
        status["heading_correction"]["shoulder"]["reset_due"], false,
        "{status}"
    );
    let line = header(&h);
    assert!(line.contains("press c"), "{line}");
    assert!(!line.contains(": h"), "{line}");

    let before = h.engine().calibration_changes();
    let fx = h.sim.command(armcap::engine::EngineCommand::Calibrate(
        CalibrationRequest::HeadingReset,
    ));
    let Some(Err(why)) = &fx.reply else {
        panic!("h after a T-pose alone was accepted: {:?}", fx.reply)
    };
    assert!(why.to_string().contains("calibrate with c"), "{why}");
    h.run_until(h.now_s + 5.0);
    assert_eq!(h.engine().calibration_changes(), before, "nothing changed");

    // After T-pose then N-pose the headings are seen: the header drops "press c", h works.
    assert!(finish(&mut h, CalibrationRequest::Guided));
    h.refresh();
    assert!(!header(&h).contains("press c"), "{}", header(&h));
    assert!(
        finish(&mut h, CalibrationRequest::HeadingReset),
        "h after c"
    );
}
