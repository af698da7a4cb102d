//! Render tests: the monitor drawn by ratatui's TestBackend from the real pipeline fed by the
//! simulator's wire bytes, with injected time (no sleeps). Snapshots are committed.

use armcap::acquisition::{ChunkDecoder, Decoded, Event, LinkSnapshot, LinkState, TimedSample};
use armcap::app::{App, RecordingView, View};
use armcap::config::{Config, SensorConfig};
use armcap::engine::{Engine, EngineCommand, EngineOptions};
use armcap::keymap::{Action, HELP};
use armcap::pipeline::CalibrationRequest;
use armcap::protocol::{LinkStats, Protocol, decoder_for};
use armcap::ui;
use ratatui::Terminal;
use ratatui::backend::TestBackend;
use ratatui::layout::Rect;

use crate::support::harness::Harness;

fn draw(app: &App, w: u16, h: u16) -> String {
    let mut t = Terminal::new(TestBackend::new(w, h)).expect("terminal");
    t.draw(|f| ui::render(f, app)).expect("draw");
    format!("{}", t.backend())
}

fn draw_pane(w: u16, h: u16, f: impl Fn(&mut ratatui::Frame, Rect)) -> String {
    let mut t = Terminal::new(TestBackend::new(w, h)).expect("terminal");
    t.draw(|frame| f(frame, frame.area())).expect("draw");
    format!("{}", t.backend())
}

/// Calibrated and moving: near the top of the forward flexion after a guided calibration.
fn calibrated() -> Harness {
    let mut h = Harness::new(&Config::default());
    h.run_until(1.0);
    let done = h.calibrate();
    h.run_until(done + 6.5);
    h
}

#[test]
fn guided_calibration_overlay_countdown_and_capture() {
    let mut h = Harness::new(&Config::default());
    h.run_until(1.0);
    h.request(CalibrationRequest::Guided);
    h.run_until(2.0);
    insta::assert_snapshot!("countdown_120x40", draw(&h.app, 120, 40));
    h.run_until(4.2);
    insta::assert_snapshot!("capturing_120x40", draw(&h.app, 120, 40));
}

#[test]
fn every_view_of_the_figure() {
    let mut h = calibrated();
    let figure = |app: &App| {
        draw_pane(50, 20, |f, r| {
            ui::figure::render(f, r, app, &ui::Theme::new(false))
        })
    };
    for view in [View::Front, View::Side, View::Top] {
        h.app.view = view;
        insta::assert_snapshot!(format!("figure_{}", view.name()), figure(&h.app));
    }
    h.app.apply(Action::Orbit {
        azimuth_deg: 45,
        elevation_deg: 30,
    });
    insta::assert_snapshot!("figure_3d", figure(&h.app));
}

#[test]
fn each_pane_alone() {
    let h = calibrated();
    let theme = ui::Theme::new(false);
    insta::assert_snapshot!(
        "pane_header",
        draw_pane(120, 1, |f, r| ui::header::render(f, r, &h.app, &theme))
    );
    insta::assert_snapshot!(
        "pane_health",
        draw_pane(120, 6, |f, r| ui::health::render(f, r, &h.app, &theme))
    );
    insta::assert_snapshot!(
        "pane_filter",
        draw_pane(120, 6, |f, r| ui::filter::render(f, r, &h.app, &theme))
    );
    insta::assert_snapshot!(
        "pane_angles",
        draw_pane(60, 18, |f, r| ui::angles::render(f, r, &h.app, &theme))
    );
    insta::assert_snapshot!(
        "pane_footer",
        draw_pane(120, 1, |f, r| ui::help::render_footer(f, r, &h.app, &theme))
    );
}

#[test]
fn a_sensor_that_stops_turns_stale_within_half_a_second() {
    let mut h = Harness::new(&Config::default());
    h.run_until(2.0);
    // The source goes silent: only time advances.
    h.now_s += 0.6;
    h.refresh();
    let states: Vec<_> = h.app.sensors.iter().map(|s| s.state.name()).collect();
    assert_eq!(states, ["stale", "stale", "stale"]);
}

#[test]
fn filter_pane_with_host_fusion() {
    let mut cfg = Config::default();
    let modes = [
        armcap::fusion::Mode::Host9d,
        armcap::fusion::Mode::Host6d,
        armcap::fusion::Mode::Board,
    ];
    for (s, m) in cfg.sensors.iter_mut().zip(modes) {
        s.fusion = m;
    }
    cfg.calibration.heading = armcap::calibration::HeadingMode::Shared;
    let mut h = Harness::new(&cfg);
    h.run_until(1.0);
    let done = h.calibrate();
    h.run_until(done + 3.0);
    let theme = ui::Theme::new(false);
    insta::assert_snapshot!(draw_pane(120, 6, |f, r| ui::filter::render(
        f, r, &h.app, &theme
    )));
}

/// Every terminal size the screen is checked at.
const SIZES: [(u16, u16); 4] = [(40, 12), (80, 24), (120, 40), (200, 60)];

/// Snapshot `app` at every size in [`SIZES`] as `NAME_WxH`.
fn at_every_size(name: &str, app: &App) {
    for (w, h) in SIZES {
        insta::assert_snapshot!(format!("{name}_{w}x{h}"), draw(app, w, h));
    }
}

/// The rows of the screen as text, for assertions.
fn screen(app: &App, w: u16, h: u16) -> String {
    let mut t = Terminal::new(TestBackend::new(w, h)).expect("terminal");
    t.draw(|f| ui::render(f, app)).expect("draw");
    let buf = t.backend().buffer();
    (0..h)
        .map(|y| (0..w).map(|x| buf[(x, y)].symbol()).collect::<String>())
        .collect::<Vec<_>>()
        .join("\n")
}

#[test]
fn every_state_at_every_size() {
    let mut h = Harness::new(&Config::default());
    h.run_until(1.5);
    at_every_size("state_uncalibrated", &h.app);
    let mut h = calibrated();
    at_every_size("state_calibrated", &h.app);

    h.app.apply(Action::ToggleLog);
    at_every_size("state_log_toggled", &h.app);
    h.app.apply(Action::ToggleLog);

    h.app.recording = Some(RecordingView {
        dir: "recordings/session-1".into(),
        elapsed_s: 75.0,
        ..RecordingView::default()
    });
    h.app.apply(Action::ToggleFreeze);
    at_every_size("state_recording_frozen", &h.app);
    h.app.apply(Action::ToggleFreeze);
    h.app.recording = None;

    disconnect(&mut h, "/dev/ttyACM0: no such device (unplugged?)");
    at_every_size("state_disconnected", &h.app);

    let mut h = Harness::new(&Config::default());
    h.run_until(0.5);
    h.app.apply(Action::ToggleHelp);
    at_every_size("state_help", &h.app);
}

/// The link drops with `reason` and the sensors go quiet for a second.
fn disconnect(h: &mut Harness, reason: &str) {
    let state = LinkState::Disconnected {
        reason: reason.into(),
    };
    let now = h.now_s + 1.0;
    let engine = h.engine();
    engine.on_acquisition_event(&Event::Link(state.clone()), now);
    let stats = Event::Stats(LinkSnapshot {
        state,
        stats: LinkStats::default(),
        reconnects: 0,
        paused: false,
        protocol: armcap::protocol::Protocol::Frame,
    });
    engine.on_acquisition_event(&stats, now);
    h.now_s = now;
    h.refresh();
}

#[test]
fn link_reason_rec_and_frozen_are_on_screen_at_every_size() {
    let mut h = calibrated();
    h.app.frozen = true;
    disconnect(&mut h, "/dev/ttyACM0: no such device (unplugged?)");
    // Frozen: the view keeps the last frame; the link line is from before the freeze, so
    // refresh the link first, then freeze. (The indicator stands for a recording: the
    // harness's engine records nothing, and a refresh shows what the engine says.)
    h.app.frozen = false;
    h.refresh();
    h.app.frozen = true;
    h.app.recording = Some(RecordingView::default());
    for (w, rows) in SIZES {
        let text = screen(&h.app, w, rows);
        let header = text.lines().next().expect("header");
        assert!(header.contains("disconnected: "), "{w}: {header}");
        assert!(header.contains("● REC"), "{w}: {header}");
        assert!(header.contains("FROZEN"), "{w}: {header}");
        assert!(
            text.contains("no data: disconnected"),
            "{w}x{rows}: the figure pane must say why it is empty\n{text}"
        );
    }
}

#[test]
fn the_help_shows_every_key_at_80x24_and_every_key_at_40x12() {
    let mut h = Harness::new(&Config::default());
    h.run_until(0.5);
    h.app.apply(Action::ToggleHelp);
    let full = screen(&h.app, 80, 24);
    for k in HELP {
        assert!(full.contains(k.keys), "80x24 lacks {}\n{full}", k.keys);
        // Long texts wrap within their column, so every word must show, not the phrase.
        for word in k.long.split(' ') {
            assert!(
                full.contains(word),
                "80x24 cuts {:?} at {word:?}\n{full}",
                k.long
            );
        }
    }
    let small = screen(&h.app, 40, 12);
    for k in HELP {
        assert!(small.contains(k.keys), "40x12 lacks {}\n{small}", k.keys);
        assert!(small.contains(k.short), "40x12 lacks {}\n{small}", k.short);
    }
}

#[test]
fn at_40x12_every_sensor_has_a_row() {
    let mut h = Harness::new(&Config::default());
    h.run_until(1.5);
    let text = screen(&h.app, 40, 12);
    for seg in ["torso", "upper_arm", "forearm"] {
        assert!(
            text.lines().any(|l| l.contains(seg) && l.contains("Hz")),
            "{seg}\n{text}"
        );
    }
}

#[test]
fn unmapped_sensors_get_rows_and_count_in_the_rate() {
    let cfg = Config::default();
    let mut h = Harness::new(&cfg);
    h.sim = armcap::engine::harness::SimHarness::new(
        &cfg,
        EngineOptions {
            source_label: "simulator".into(),
            ..EngineOptions::default()
        },
    )
    .with_fanout(5);
    h.run_until(2.5);
    h.refresh();
    let ids: Vec<u8> = h.app.unmapped.iter().map(|s| s.id).collect();
    assert_eq!(ids, [3, 4]);
    let rate = h.app.link.total_rate_hz;
    assert!((480.0..520.0).contains(&rate), "header rate {rate}");
    insta::assert_snapshot!("unmapped_80x24", draw(&h.app, 80, 24));
    insta::assert_snapshot!("unmapped_40x12", draw(&h.app, 40, 12));
}

#[test]
fn a_config_that_maps_only_the_torso_says_so_and_refuses_to_calibrate() {
    let cfg = Config {
        sensors: vec![SensorConfig {
            id: 0,
            segment: armcap::kinematics::Segment::Torso.into(),
            fusion: armcap::fusion::Mode::Board,
        }],
        ..Config::default()
    };
    let mut h = Harness::new(&cfg);
    h.run_until(1.5);
    let fx = h
        .sim
        .command(EngineCommand::Calibrate(CalibrationRequest::Guided));
    let reply = fx.reply.expect("a reply").expect_err("refused").to_string();
    assert!(reply.contains("upper_arm, forearm"), "{reply}");
    h.run_until(2.0);
    assert!(h.app.calibration.guided.is_none(), "no capture started");
    let ids: Vec<u8> = h.app.unmapped.iter().map(|s| s.id).collect();
    assert_eq!(ids, [1, 2], "the other two streams are shown, unmapped");
    insta::assert_snapshot!("torso_only_80x24", draw(&h.app, 80, 24));
}

#[test]
fn nothing_is_drawn_before_any_data() {
    let mut h = Harness::new(&Config::default());
    h.refresh();
    assert!(h.app.no_data());
    let text = screen(&h.app, 80, 24);
    assert!(text.contains("no data"), "{text}");
    assert!(
        !text.contains('⠒') && !text.contains('⡇'),
        "no figure while nothing streams\n{text}"
    );
    insta::assert_snapshot!("no_data_80x24", draw(&h.app, 80, 24));
}

#[test]
fn t_with_independent_headings_asks_first_and_its_warning_is_readable_at_80x24() {
    let mut h = Harness::new(&Config::default());
    h.run_until(1.0);
    assert_eq!(
        h.app.apply(Action::StartTPoseCalibration),
        armcap::app::Request::None
    );
    insta::assert_snapshot!("tpose_question_80x24", draw(&h.app, 80, 24));
    insta::assert_snapshot!("tpose_question_40x12", draw(&h.app, 40, 12));
    let text = screen(&h.app, 80, 24);
    for part in ["t: T-pose only anyway", "Esc: cancel", "tens of degrees."] {
        assert!(text.contains(part), "{part}\n{text}");
    }
    // The second `t` calibrates from the T-pose; the result's warning is shown whole.
    let again = h.app.apply(Action::StartTPoseCalibration);
    assert_eq!(
        again,
        armcap::app::Request::Pipeline(Action::StartTPoseCalibration)
    );
    h.request(CalibrationRequest::TPoseOnly);
    let before = h.engine().calibration_changes();
    let deadline = h.now_s + 30.0;
    while h.engine().calibration_changes() == before && h.now_s < deadline {
        let t = h.now_s + 0.1;
        h.run_until(t);
    }
    assert_ne!(h.engine().calibration_changes(), before, "T-pose solved");
    h.run_until(h.now_s + 0.5);
    let text = screen(&h.app, 80, 24);
    let flat: String = text
        .lines()
        .map(|l| l.trim_matches(|c| c == '│' || c == ' '))
        .collect::<Vec<_>>()
        .join(" ");
    assert!(
        flat.contains("assumed to share the torso's heading"),
        "the warning's end is on screen\n{text}"
    );
    insta::assert_snapshot!("tpose_warning_80x24", draw(&h.app, 80, 24));
}

#[test]
fn the_replay_footer_offers_the_replay_keys() {
    let mut h = Harness::new(&Config::default());
    h.run_until(0.5);
    h.app.replay = true;
    let theme = ui::Theme::new(false);
    let footer = draw_pane(80, 1, |f, r| ui::help::render_footer(f, r, &h.app, &theme));
    for k in [
        "p pause",
        "+/- speed",
        "]/[ seek",
        "n/b markers",
        "? help",
        "q quit",
    ] {
        assert!(footer.contains(k), "{k}: {footer}");
    }
    assert!(
        !footer.contains("r rec"),
        "no recording in a replay: {footer}"
    );
    insta::assert_snapshot!("replay_footer_80", footer);
}

#[test]
fn an_undefined_angle_is_explained() {
    let mut h = Harness::new(&Config::default());
    h.run_until(1.0);
    h.calibrate();
    // The subject's script comes back to a hanging arm (plane of elevation undefined) once the
    // calibration result has left the screen.
    let hanging = |h: &Harness| {
        h.app.calibration.guided.is_none()
            && h.app
                .arm()
                .angles
                .as_ref()
                .is_some_and(|a| !a.readings[0].valid)
    };
    let deadline = h.now_s + 60.0;
    while !hanging(&h) && h.now_s < deadline {
        let t = h.now_s + 0.1;
        h.run_until(t);
    }
    assert!(hanging(&h), "the arm never hung with the overlay closed");
    let text = screen(&h.app, 80, 24);
    assert!(text.contains("? = plane undefined"), "{text}");
    insta::assert_snapshot!("undefined_angle_80x24", draw(&h.app, 80, 24));
}

/// A stock i2cdevlib sketch: teapot packets for sensor 0 only, through the real teapot decoder.
fn teapot_engine(cfg: &Config, until_s: f64) -> (Engine, f64) {
    let mut engine = Engine::new(cfg, EngineOptions::default());
    let mut chunks = ChunkDecoder::new(Box::new(|| decoder_for(Protocol::Teapot)));
    let connected = LinkState::Connected {
        path: "/dev/ttyACM0".into(),
    };
    engine.on_acquisition_event(&Event::Link(connected.clone()), 0.0);
    let (mut t, mut counter, mut out) = (0.0, 0u8, Vec::new());
    while t < until_s {
        let mut bytes = Vec::new();
        armcap::protocol::teapot::encode_packet([16384, 0, 0, 0], 0, counter, &mut bytes);
        counter = counter.wrapping_add(1);
        chunks.feed(t, &bytes, &mut out);
        for d in out.drain(..) {
            let ev = match d {
                Decoded::Sample(host_time_s, sample) => Event::Sample(TimedSample {
                    host_time_s,
                    sample,
                }),
                Decoded::Other(m) => Event::Device(m),
            };
            engine.on_acquisition_event(&ev, t);
        }
        let stats = Event::Stats(LinkSnapshot {
            state: connected.clone(),
            stats: chunks.stats(),
            reconnects: 0,
            paused: false,
            protocol: armcap::protocol::Protocol::Teapot,
        });
        engine.on_acquisition_event(&stats, t);
        engine.on_frame(t);
        t += 0.01;
    }
    (engine, t)
}

#[test]
fn one_teapot_sensor_says_the_others_need_the_armcap_firmware() {
    let cfg = Config::default();
    let (engine, now) = teapot_engine(&cfg, 2.0);
    let mut app = App::new(&cfg, "/dev/ttyACM0".into());
    app.show_log = false;
    app.color = false;
    app.refresh(&engine.status(now));
    for (w, rows) in [(40, 12), (80, 24), (120, 40)] {
        let text = screen(&app, w, rows);
        assert!(
            text.contains("1 sensor only") || text.contains("one sensor on this teapot"),
            "{w}x{rows}\n{text}"
        );
    }
    insta::assert_snapshot!("teapot_one_sensor_80x24", draw(&app, 80, 24));
    insta::assert_snapshot!("teapot_one_sensor_40x12", draw(&app, 40, 12));
}

/// A mapped sensor that never streams is named at the foot of the health pane once the source
/// has been connected for `ABSENT_AFTER_S`, in the words of the stderr warning when they fit,
/// shorter when not.
#[test]
fn a_mapped_sensor_that_never_streams_is_named_in_the_health_pane() {
    let mut cfg = Config::default();
    cfg.sensors[2].id = 5;
    let mut h = Harness::new(&cfg);
    let theme = ui::Theme::new(false);
    let pane =
        |h: &Harness, w: u16| draw_pane(w, 7, |f, r| ui::health::render(f, r, &h.app, &theme));
    h.run_until(armcap::engine::ABSENT_AFTER_S - 1.0);
    assert!(!pane(&h, 120).contains("sends nothing"));
    assert!(!pane(&h, 120).contains("has sent nothing"));
    h.run_until(armcap::engine::ABSENT_AFTER_S + 1.0);
    let wide = pane(&h, 160);
    assert!(
        wide.contains("forearm (sensor 5) has sent nothing in")
            && wide.contains("the device's HELLO does not list it"),
        "{wide}"
    );
    let narrow = pane(&h, 70);
    assert!(
        narrow.contains("forearm (sensor 5) sends nothing: check wiring and id map"),
        "{narrow}"
    );
    assert!(
        pane(&h, 40).contains("sensor 5 sends nothing"),
        "{}",
        pane(&h, 40)
    );
}

/// A sensor with no quaternion yet (absent) shows a dash in the quaternion column, not the
/// zero rotation `+0.000 +0.000 +0.000 +0.000` it once showed; the others show theirs.
#[test]
fn an_absent_sensor_shows_no_quaternion() {
    let mut cfg = Config::default();
    cfg.sensors[2].id = 5;
    let mut h = Harness::new(&cfg);
    h.run_until(2.0);
    let theme = ui::Theme::new(false);
    let pane = draw_pane(160, 7, |f, r| ui::health::render(f, r, &h.app, &theme));
    assert!(pane.contains("quaternion w x y z"), "{pane}");
    let row = |segment: &str| {
        pane.lines()
            .find(|l| l.contains(segment))
            .unwrap_or_else(|| panic!("{segment} row: {pane}"))
            .to_string()
    };
    let forearm = row("forearm");
    assert!(!forearm.contains("+0.000"), "{forearm}");
    assert!(forearm.matches('—').count() >= 2, "{forearm}");
    for streaming in ["torso", "upper_arm"] {
        let r = row(streaming);
        assert!(r.contains(" +0.") || r.contains(" -0."), "{r}");
    }
}

/// `c` with a mapped sensor that never streams: the pose is given up after a few windows, and
/// the overlay names the silent sensor and its id (it once retried "again: no forearm samples in
/// the window" for ever).
#[test]
fn calibrating_with_a_silent_sensor_stops_and_names_it() {
    let mut cfg = Config::default();
    cfg.sensors[2].id = 5;
    let mut h = Harness::new(&cfg);
    h.run_until(1.0);
    h.request(CalibrationRequest::Guided);
    let deadline = h.now_s + 15.0;
    let why = loop {
        assert!(h.now_s < deadline, "the capture never gave up");
        h.run_until(h.now_s + 0.1);
        let st = h.sim.engine.status(h.now_s);
        if let Some(armcap::engine::status::GuidedStatus::Failed { why, .. }) =
            st.calibration.guided
        {
            break why;
        }
    };
    assert!(
        why.contains("the forearm sensor (id 5) sends nothing"),
        "{why}"
    );
    let screen = draw_pane(80, 24, |f, _| ui::render(f, &h.app));
    assert!(screen.contains("sends nothing"), "{screen}");
}
