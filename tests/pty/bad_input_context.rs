//! Flags and configuration that would do nothing where they are given are refused with a
//! message, or honoured — never silently ignored: `--speed` on a serial port, `--port`,
//! `--baud` or `--protocol` with `--replay`, `--speed` given to `record`, a config file that
//! sets a port but no source kind (which would run the simulator). `--side` and `--heading`
//! with `--replay` are honoured, as `export` takes them.

use std::path::Path;
use std::process::{Command, Output};

use crate::support::pty;
use crate::support::synthetic;

fn armcap_in(cwd: &Path, args: &[&str]) -> Output {
    pty::output(
        Command::new(env!("CARGO_BIN_EXE_armcap"))
            .args(args)
            .current_dir(cwd)
            .env("XDG_CONFIG_HOME", cwd)
            .env("XDG_DATA_HOME", cwd),
    )
    .expect("run armcap")
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

#[test]
fn speed_on_a_serial_port_is_refused_and_on_the_simulator_honoured() {
    let tmp = tempfile::tempdir().expect("tmp");
    let (_device, port, _host) = pty::pty();
    for prefix in [&["monitor", "--headless"][..], &[][..]] {
        let mut args = prefix.to_vec();
        args.extend(["--port", &port, "--speed", "2", "--duration", "5"]);
        let o = armcap_in(tmp.path(), &args);
        let err = stderr(&o);
        assert_eq!(o.status.code(), Some(1), "{args:?}: {err}");
        assert!(
            err.contains("--speed") && err.contains("--replay") && err.contains("serial port"),
            "{args:?}: {err}"
        );
        assert!(o.stdout.is_empty(), "{args:?}: nothing ran");
    }
    let o = armcap_in(
        tmp.path(),
        &[
            "monitor",
            "--headless",
            "--port",
            "sim",
            "--speed",
            "4",
            "--duration",
            "1.5",
        ],
    );
    assert!(o.status.success(), "{}", stderr(&o));
    let stdout = String::from_utf8_lossy(&o.stdout);
    let last: serde_json::Value =
        serde_json::from_str(stdout.lines().last().expect("a line")).expect("json");
    // Four simulated seconds a second: well over the 100 Hz × 1.5 s of real time per sensor.
    let torso = last["sensors"]["torso"]["samples"]
        .as_u64()
        .expect("samples");
    assert!(torso > 250, "{last}");
}

#[test]
fn source_flags_with_a_replay_are_refused() {
    let tmp = tempfile::tempdir().expect("tmp");
    let dir = tmp.path().join("s");
    synthetic::record_sim(&dir, 1.0, &[]);
    let d = dir.to_str().expect("utf-8");
    for extra in [
        &["--port", "/dev/ttyACM0"][..],
        &["--port", "sim"][..],
        &["--baud", "9600"][..],
        &["--protocol", "text"][..],
    ] {
        let mut args = vec!["monitor", "--headless", "--replay", d];
        args.extend_from_slice(extra);
        let o = armcap_in(tmp.path(), &args);
        let err = stderr(&o);
        assert_eq!(o.status.code(), Some(1), "{args:?}: {err}");
        assert!(
            err.contains(extra[0]) && err.contains("no effect with --replay"),
            "{args:?}: {err}"
        );
        assert!(o.stdout.is_empty(), "{args:?}");
    }
}

#[test]
fn side_and_heading_with_a_replay_are_honoured() {
    use armcap::calibration::HeadingMode;
    use armcap::commands::args::{MonitorArgs, SourceArgs};
    use armcap::kinematics::Side;
    let tmp = tempfile::tempdir().expect("tmp");
    let dir = tmp.path().join("s");
    synthetic::record_sim(&dir, 1.0, &[]);
    let live = armcap::config::Config::default();
    let plain = MonitorArgs {
        replay: Some(dir.clone()),
        ..MonitorArgs::default()
    };
    let recorded =
        armcap::commands::source::replay_config(&dir, &live, &plain.source).expect("cfg");
    let args = MonitorArgs {
        source: SourceArgs {
            side: Some(Side::Left),
            heading: Some(HeadingMode::Shared),
            ..SourceArgs::default()
        },
        ..plain
    };
    let cfg = armcap::commands::source::replay_config(&dir, &live, &args.source).expect("cfg");
    assert_eq!(recorded.body.side, Side::Right, "the recorded side");
    assert_eq!(cfg.body.side, Side::Left);
    assert_eq!(cfg.calibration.heading, HeadingMode::Shared);
    let d = dir.to_str().expect("utf-8");
    let o = armcap_in(
        tmp.path(),
        &[
            "monitor",
            "--headless",
            "--replay",
            d,
            "--side",
            "left",
            "--speed",
            "8",
        ],
    );
    assert!(o.status.success(), "{}", stderr(&o));
}

#[test]
fn record_takes_no_monitor_flags() {
    let tmp = tempfile::tempdir().expect("tmp");
    let out = tmp.path().join("rec");
    let o = out.to_str().expect("utf-8");
    for args in [
        vec!["record", "--port", "sim", "--speed", "2", "-o", o],
        vec!["--speed", "2", "record", "--port", "sim", "-o", o],
        vec!["--replay", o, "record", "--port", "sim", "-o", o],
    ] {
        let r = armcap_in(tmp.path(), &args);
        let err = stderr(&r);
        assert!(!r.status.success(), "{args:?}: {err}");
        assert!(
            err.contains("--speed") || err.contains("--replay"),
            "{args:?}: {err}"
        );
        assert!(!out.exists(), "{args:?}: nothing recorded");
    }
}

#[test]
fn a_config_with_a_port_but_no_kind_is_refused_at_its_line() {
    let tmp = tempfile::tempdir().expect("tmp");
    // ./config.toml, the way a user writes one next to their data.
    std::fs::write(
        tmp.path().join("config.toml"),
        "# my board\n[source]\nport = \"/dev/ttyUSB0\"\n",
    )
    .expect("config");
    for args in [
        vec!["monitor", "--headless", "--duration", "0.5"],
        vec!["--headless", "--duration", "0.5"],
        vec!["record", "--duration", "0.5", "-o", "rec"],
    ] {
        let o = armcap_in(tmp.path(), &args);
        let err = stderr(&o);
        assert_eq!(o.status.code(), Some(1), "{args:?}: {err}");
        assert!(
            err.contains("config.toml:3: source.port: ") && err.contains("kind = \"serial\""),
            "{args:?}: {err}"
        );
        assert!(o.stdout.is_empty(), "{args:?}: the simulator did not run");
    }
    assert!(!tmp.path().join("rec").exists());
    // Saying which kind makes it run (the port is refused as a port, not ignored).
    std::fs::write(
        tmp.path().join("config.toml"),
        "[source]\nkind = \"serial\"\nport = \"/dev/ttyNOPE\"\n",
    )
    .expect("config");
    let o = armcap_in(tmp.path(), &["monitor", "--headless", "--duration", "1"]);
    assert!(stderr(&o).contains("/dev/ttyNOPE"), "{}", stderr(&o));
}
