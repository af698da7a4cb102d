//! The monitor with both arms tracked, drawn from the simulated subject's five boards after one
//! guided calibration, while both arms move (the left one late and smaller): at 120×40 every
//! board has its row and each arm its angles beside its truth; 80×24 and 40×12 keep what they
//! can (the order in which panes give way is in docs/RELIABILITY.md, "Both arms on a small
//! screen").

use armcap::app::App;
use armcap::config::Config;
use armcap::kinematics::Arms;
use ratatui::Terminal;
use ratatui::backend::TestBackend;

use crate::support::harness::Harness;

fn draw(app: &App, w: u16, h: u16) -> String {
    let mut t = Terminal::new(TestBackend::new(w, h)).expect("terminal");
    t.draw(|f| armcap::ui::render(f, app)).expect("draw");
    format!("{}", t.backend())
}

/// Both arms calibrated and moving: near the top of the right arm's forward flexion.
fn calibrated() -> Harness {
    let mut h = Harness::new(&Config::with_arms(Arms::Both));
    h.run_until(1.0);
    let done = h.calibrate();
    h.run_until(done + 6.5);
    h
}

#[test]
fn both_arms_calibrated_and_moving_at_three_sizes() {
    let h = calibrated();
    assert_eq!(h.app.arms.len(), 2, "two arms in the view");
    // Every size names each board's segment in full: the two arms' rows never read alike.
    for (w, ht) in [(120, 40), (80, 24), (40, 12)] {
        let text = draw(&h.app, w, ht);
        for seg in [
            "torso",
            "upper_arm_right",
            "forearm_right",
            "upper_arm_left",
            "forearm_left",
        ] {
            assert!(text.contains(seg), "{w}x{ht} lacks {seg}\n{text}");
        }
    }
    insta::assert_snapshot!("both_arms_120x40", draw(&h.app, 120, 40));
    insta::assert_snapshot!("both_arms_80x24", draw(&h.app, 80, 24));
    insta::assert_snapshot!("both_arms_40x12", draw(&h.app, 40, 12));
}
