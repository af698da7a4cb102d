//! `armcap fuse` end to end on a small synthetic file: one output row per input row, sensor
//! column kept, level sensor fused to a level quaternion, bad rows reported with line numbers.

use std::io::Write;

use armcap::commands::fuse::{FuseArgs, FuseMode, run};

fn write_input(dir: &std::path::Path, bad_row: bool) -> std::path::PathBuf {
    let path = dir.join("in.csv");
    let mut f = std::fs::File::create(&path).expect("create");
    writeln!(f, "sensor,t,gx,gy,gz,ax,ay,az,mx,my,mz").expect("write");
    for i in 0..2000 {
        let t = f64::from(i) * 0.01;
        for sensor in ["torso", "forearm"] {
            // Mag only every third row, as a slow magnetometer would.
            let mag = if i % 3 == 0 { "0,20,-40" } else { ",," };
            writeln!(f, "{sensor},{t},0,0,0,0,0,9.81,{mag}").expect("write");
        }
    }
    if bad_row {
        writeln!(f, "torso,20.0,0,0,zero,0,0,9.81,,,").expect("write");
    }
    path
}

fn args(input: std::path::PathBuf, output: std::path::PathBuf, offline: bool) -> FuseArgs {
    FuseArgs {
        input,
        output,
        mode: FuseMode::NineD,
        offline,
        rate: None,
        skip_invalid: false,
    }
}

#[test]
fn fuses_every_row_causally_and_offline() {
    let dir = tempfile::tempdir().expect("tempdir");
    let input = write_input(dir.path(), false);
    for offline in [false, true] {
        let out = dir.path().join(format!("out_{offline}.csv"));
        run(args(input.clone(), out.clone(), offline)).expect("fuse runs");
        let text = std::fs::read_to_string(&out).expect("output");
        let lines: Vec<&str> = text.lines().collect();
        assert_eq!(lines[0], "sensor,t,qw,qx,qy,qz");
        assert_eq!(lines.len(), 1 + 4000);
        let last: Vec<f64> = lines[3999]
            .split(',')
            .skip(2)
            .map(|c| c.parse().expect("number"))
            .collect();
        // Level and facing north: identity (up to sign).
        assert!(last[0].abs() > 0.9999, "offline={offline}: {last:?}");
    }
}

#[test]
fn bad_row_is_an_error_with_its_line_unless_skipped() {
    let dir = tempfile::tempdir().expect("tempdir");
    let input = write_input(dir.path(), true);
    let out = dir.path().join("out.csv");
    let err = run(args(input.clone(), out.clone(), false)).expect_err("bad row fails");
    assert!(format!("{err:#}").contains("line 4002"), "{err:#}");
    run(FuseArgs {
        skip_invalid: true,
        ..args(input, out.clone(), false)
    })
    .expect("skips");
    assert_eq!(
        std::fs::read_to_string(&out)
            .expect("output")
            .lines()
            .count(),
        1 + 4000
    );
}

/// The binary's output rows as `[qw, qx, qy, qz]`.
fn read_quats(path: &std::path::Path) -> Vec<[f64; 4]> {
    let text = std::fs::read_to_string(path).expect("read output");
    text.lines()
        .skip(1)
        .map(|l| {
            let c: Vec<f64> = l
                .split(',')
                .skip(2)
                .map(|x| x.parse().expect("number"))
                .collect();
            [c[0], c[1], c[2], c[3]]
        })
        .collect()
}

#[test]
fn physically_impossible_rows_fail_at_their_line_or_are_skipped_counted_and_never_poison() {
    let dir = tempfile::tempdir().expect("tempdir");
    let clean = write_input(dir.path(), false);
    let text = std::fs::read_to_string(&clean).expect("read");
    let mut lines: Vec<String> = text.lines().map(str::to_owned).collect();
    // One absurd gyro, one accel beyond 16 g, one NaN magnetometer, one infinite gyro.
    let bad = [
        "torso,5.005,1e300,0,0,0,0,9.81,,,",
        "forearm,7.005,0,0,0,0,0,1e6,,,",
        "torso,9.005,0,0,0,0,0,9.81,nan,20,-40",
        "forearm,11.005,0,-inf,0,0,0,9.81,,,",
    ];
    for (k, b) in bad.iter().enumerate() {
        lines.insert(1001 + 1000 * k, (*b).to_owned());
    }
    let poisoned = dir.path().join("poisoned.csv");
    std::fs::write(&poisoned, lines.join("\n") + "\n").expect("write");
    // A user's CSV: the first impossible row is an error at its line, nothing written.
    let refused = dir.path().join("refused.csv");
    let o = std::process::Command::new(env!("CARGO_BIN_EXE_armcap"))
        .arg("fuse")
        .arg(&poisoned)
        .arg("-o")
        .arg(&refused)
        .output()
        .expect("run armcap fuse");
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(
        err.contains("poisoned.csv")
            && err.contains("line 1002:")
            && err.contains("--skip-invalid"),
        "{err}"
    );
    assert!(!refused.exists());
    for offline in ["", "--offline"] {
        let (a, b) = (dir.path().join("a.csv"), dir.path().join("b.csv"));
        let mut outs = Vec::new();
        for (input, out) in [(&clean, &a), (&poisoned, &b)] {
            let mut cmd = std::process::Command::new(env!("CARGO_BIN_EXE_armcap"));
            cmd.arg("fuse")
                .arg(input)
                .arg("-o")
                .arg(out)
                .arg("--skip-invalid");
            if !offline.is_empty() {
                cmd.arg(offline);
            }
            let o = cmd.output().expect("run armcap fuse");
            assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
            outs.push(String::from_utf8_lossy(&o.stderr).into_owned());
        }
        assert!(outs[0].is_empty(), "{}", outs[0]);
        assert!(
            outs[1].contains("skipped 4 rows with physically impossible values"),
            "{offline}: {}",
            outs[1]
        );
        let (qa, qb) = (read_quats(&a), read_quats(&b));
        assert_eq!(
            qb.len(),
            qa.len() + bad.len(),
            "one output row per input row"
        );
        assert!(
            qb.iter().flatten().all(|x| x.is_finite()),
            "{offline}: NaN rows"
        );
        // Without the bad rows, the rest is what the clean file gives.
        let mut kept = qb.clone();
        for k in (0..bad.len()).rev() {
            kept.remove(1000 + 1000 * k);
        }
        let worst = qa
            .iter()
            .zip(&kept)
            .map(|(x, y)| {
                let dot: f64 = x.iter().zip(y).map(|(p, q)| p * q).sum();
                1.0 - dot.abs()
            })
            .fold(0.0, f64::max);
        assert!(worst < 1e-6, "{offline}: worst 1 − |q·q'| = {worst}");
    }
}
