//! Over the real serial path (`armcap simulate --pty`), the simulated subject follows the cues of
//! a guided calibration written back to the port, as it does on the built-in source: a guided
//! calibration completes against a separate simulator process, driven by the monitor's own
//! live session (acquisition thread → engine, cues back as commands).

use std::io::{BufRead, BufReader};
use std::process::{Command, Stdio};
use std::sync::mpsc::channel;
use std::time::{Duration, Instant};

use armcap::acquisition::{self, AcquisitionSettings, PortSpec};
use armcap::config::Config;
use armcap::engine::live::LiveSession;
use armcap::engine::{Engine, EngineCommand, EngineOptions};
use armcap::pipeline::CalibrationRequest;

use crate::support::pty;

/// How long the whole exchange may take on a loaded machine.
const DEADLINE: Duration = Duration::from_secs(60);
/// Simulator script time to wait before asking: 6 s in, the subject is flexing its shoulder, far
/// from either calibration pose, so only the cues can bring it to the T-pose and the N-pose.
const ASK_AFTER_S: f64 = 6.0;
/// Longest wait for one pump.
const PUMP: Duration = Duration::from_millis(50);

#[test]
fn guided_calibration_completes_through_a_pty_simulator() {
    let mut child = pty::spawn(
        Command::new(env!("CARGO_BIN_EXE_armcap"))
            .args(["simulate", "--pty", "--duration", "120"])
            .stdout(Stdio::piped())
            .stderr(Stdio::null()),
    )
    .expect("start armcap simulate");
    let mut first = String::new();
    BufReader::new(child.stdout.take().expect("stdout"))
        .read_line(&mut first)
        .expect("path line");
    let path = first.trim().to_string();

    let (tx, rx) = channel();
    let settings = AcquisitionSettings::new(PortSpec::Serial(path.into()));
    let epoch = settings.epoch;
    let acq = acquisition::spawn(settings, tx).expect("spawn");
    let mut cfg = Config::default();
    cfg.calibration.countdown_s = 1.0;
    let mut live = LiveSession::new(Engine::new(&cfg, EngineOptions::default()), acq, rx, epoch);
    let deadline = Instant::now() + DEADLINE;
    let mut first_data_s = None;
    let mut requested = false;
    while live.engine.calibration().is_none() && Instant::now() < deadline {
        live.pump(Instant::now() + PUMP).expect("acquisition alive");
        let now = live.now_s();
        if live
            .engine
            .pipeline()
            .raw_orientations(armcap::kinematics::Side::Right)
            .is_some()
        {
            first_data_s.get_or_insert(now);
        }
        if !requested && first_data_s.is_some_and(|t| now - t > ASK_AFTER_S) {
            live.command(EngineCommand::Calibrate(CalibrationRequest::Guided));
            requested = true;
        }
    }
    let calibrated = live.engine.calibration().map(|c| c.calibration.clone());
    let (clean, _) = live.shutdown(Duration::from_millis(200));
    let _ = pty::status(Command::new("kill").args(["-TERM", &child.id().to_string()]));
    let _ = child.wait();
    assert!(clean, "the acquisition thread ended cleanly");
    assert!(requested, "the stream reached the engine");
    let cal = calibrated.expect("the guided calibration completed over the pty");
    let [ua, fa] = cal.primary().quality.t_to_n_angle_deg.expect("T+N");
    assert!(
        (ua - 90.0).abs() < 3.0 && (fa - 90.0).abs() < 3.0,
        "T→N {ua} {fa}"
    );
}
