//! A replay on screen: a session recorded in-process (the simulated subject, in the TUI's own
//! `recordings/session-<UTC>` layout) played through the real `Replayer` into the engine, the
//! view refreshed at the playhead as the TUI does once per frame (wall time injected). The
//! header keeps position, speed, pause and end at 80×24 and 40×12; the path goes first.

use armcap::app::{App, PlaybackView};
use armcap::config::Config;
use armcap::engine::offline::recorded_timeline;
use armcap::engine::replay::Replayer;
use armcap::engine::{Engine, EngineOptions};
use armcap::recording::session::Session;
use armcap::ui;
use ratatui::Terminal;
use ratatui::backend::TestBackend;

use crate::support::synthetic;

/// The session directory, relative to the working directory, as the TUI's `r` names it.
const SESSION: &str = "recordings/session-20260101T120000123";
/// Simulated seconds recorded.
const SECONDS: f64 = 6.0;
/// One TUI frame of wall time, s.
const FRAME_S: f64 = 1.0 / 30.0;

/// A replay of a recorded session and the view over it.
struct Replay {
    _tmp: tempfile::TempDir,
    replayer: Replayer,
    engine: Engine,
    app: App,
    wall_s: f64,
}

impl Replay {
    fn new() -> Replay {
        let tmp = tempfile::tempdir().expect("tmp");
        let dir = tmp.path().join(SESSION);
        synthetic::record_sim(&dir, SECONDS, &[]);
        let session = Session::open(&dir).expect("open");
        let cfg = Config::default();
        let (timeline, _) = recorded_timeline(&session, &cfg).expect("timeline");
        let mut replayer = Replayer::open(&session, timeline).expect("replay");
        let mut engine = Engine::new(&cfg, EngineOptions::default());
        replayer.begin(&mut engine, 0.0);
        let mut app = App::new(&cfg, format!("replay {SESSION}"));
        app.replay = true;
        app.show_log = false;
        app.color = false;
        Replay {
            _tmp: tmp,
            replayer,
            engine,
            app,
            wall_s: 0.0,
        }
    }

    /// Play frame by frame until wall time `wall_s`, refreshing the view as the TUI does.
    fn play_until(&mut self, wall_s: f64) {
        while self.wall_s < wall_s {
            self.wall_s = (self.wall_s + FRAME_S).min(wall_s);
            self.frame();
        }
    }

    fn frame(&mut self) {
        let pos = self.replayer.pump(&mut self.engine, self.wall_s);
        self.engine.on_frame(pos);
        self.app.playback = Some(PlaybackView::of(self.replayer.clock(), self.wall_s));
        self.app.refresh(&self.engine.status(pos));
    }
}

fn draw(app: &App, w: u16, h: u16) -> String {
    let mut t = Terminal::new(TestBackend::new(w, h)).expect("terminal");
    t.draw(|f| ui::render(f, app)).expect("draw");
    format!("{}", t.backend())
}

/// The header row of a drawn screen.
fn header(screen: &str) -> &str {
    screen.lines().next().unwrap_or_default()
}

/// The two small sizes, each drawn, its header checked for `shown` and snapshotted.
fn at_small_sizes(name: &str, app: &App, shown: [&str; 2]) {
    for ((w, h), want) in [(80, 24), (40, 12)].into_iter().zip(shown) {
        let screen = draw(app, w, h);
        assert!(header(&screen).contains(want), "{w}x{h}: {want}\n{screen}");
        insta::assert_snapshot!(format!("{name}_{w}x{h}"), screen);
    }
}

#[test]
fn a_replay_header_shows_position_speed_pause_and_end_at_80x24_and_40x12() {
    let mut r = Replay::new();
    let (first, last) = r.replayer.clock().span();
    assert!(
        first.abs() < 0.1 && last - first > SECONDS - 0.1,
        "{first}..{last}"
    );
    r.play_until(2.0);
    at_small_sizes("replay_playing", &r.app, ["2.0/6.0 s ×1", "2.0/6.0 s ×1"]);
    let full = draw(&r.app, 200, 60);
    assert!(
        header(&full).contains(&format!("replay {SESSION} │ 2.0/6.0 s ×1 │")),
        "the whole path when it fits:\n{full}"
    );
    r.replayer.set_speed(4.0, r.wall_s);
    r.replayer.set_paused(true, r.wall_s);
    r.play_until(3.0);
    at_small_sizes(
        "replay_paused",
        &r.app,
        ["2.0/6.0 s ×4, paused", "2.0/6.0 s ×4, paused"],
    );
    r.replayer.set_paused(false, r.wall_s);
    r.play_until(4.5);
    assert!(r.replayer.clock().at_end(r.wall_s));
    at_small_sizes(
        "replay_end",
        &r.app,
        ["6.0/6.0 s ×4, end", "6.0/6.0 s ×4, end"],
    );
}
