//! The wireless boards on screen: a UDP session of three simulated boards (one restarted, two
//! sending the same sensor id) drawn by TestBackend from the engine's status, on injected time.
//! The boards box sits under the sensors wherever the full table fits, names the conflict, and
//! leaves small screens to the sensors alone.

use armcap::app::App;
use armcap::config::Config;
use armcap::engine::EngineOptions;
use armcap::engine::harness_udp::UdpHarness;
use armcap::sim::boards::BoardsSettings;
use armcap::ui;
use ratatui::Terminal;
use ratatui::backend::TestBackend;

fn draw(app: &App, w: u16, h: u16) -> String {
    let mut t = Terminal::new(TestBackend::new(w, h)).expect("terminal");
    t.draw(|f| ui::render(f, app)).expect("draw");
    format!("{}", t.backend())
}

fn session() -> App {
    let cfg = Config::default();
    let boards = BoardsSettings {
        groups: vec![vec![0], vec![1, 2], vec![2]],
        skew_ppm: vec![40.0, -25.0, 10.0],
        reboot: Some((0, 4.0)),
        ..BoardsSettings::default()
    };
    let mut h = UdpHarness::new(&cfg, EngineOptions::default(), &boards);
    h.run_until(9.0, 0.01);
    let mut app = App::new(&cfg, "udp://127.0.0.1:47800".into());
    app.show_log = false;
    app.color = false;
    app.refresh(&h.engine.status(h.now_s));
    app
}

#[test]
fn the_boards_box_lists_every_board_and_names_the_conflict() {
    let app = session();
    assert_eq!(app.boards.rows.len(), 3);
    let screen = draw(&app, 120, 40);
    for b in ["127.0.0.1:50000", "127.0.0.1:50001", "127.0.0.1:50002"] {
        assert!(screen.contains(b), "{b} missing:\n{screen}");
    }
    assert!(
        screen.contains("sensor 2 is sent by two boards"),
        "{screen}"
    );
    assert!(screen.contains("restarted"), "{screen}");
    insta::assert_snapshot!("boards_120x40", screen);
    let small = draw(&app, 80, 24);
    assert!(
        small.contains(" boards "),
        "80x24 keeps the boards box:\n{small}"
    );
    let tiny = draw(&app, 40, 12);
    assert!(
        !tiny.contains(" boards "),
        "40x12 is the sensors' alone:\n{tiny}"
    );
    assert!(tiny.contains("forearm"), "{tiny}");
}
