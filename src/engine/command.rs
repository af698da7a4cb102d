//! Operator commands to the engine, and the line syntax the headless monitor and `record` read
//! from stdin (one command per line).
//!
//! Owns the command set and its text form; the TUI's keys map onto the same commands
//! ([`crate::keymap`]). Must not execute anything (that is [`super::Engine::on_command`]).

use std::path::PathBuf;

pub use super::setup::{AssignStep, Switch};
use crate::pipeline::CalibrationRequest;

/// What an operator can ask of the engine.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum EngineCommand {
    /// A calibration action (guided, T-pose, heading reset, undo, cancel, magnetometer).
    Calibrate(CalibrationRequest),
    /// Start recording, into `dir` or a fresh `recordings/session-…`.
    RecordStart {
        /// Session directory to create.
        dir: Option<PathBuf>,
    },
    /// Stop recording.
    RecordStop,
    /// Start or stop recording (the TUI's `r`).
    RecordToggle,
    /// Put a marker into the recording.
    Marker {
        /// Free text; `None` numbers it.
        label: Option<String>,
    },
    /// Identify mode: name the board being moved or tapped now.
    Identify(Switch),
    /// The guided sensor assignment (start, confirm, cancel).
    Assign(AssignStep),
    /// Write the subject profile now.
    SaveSubject,
}

/// A stdin line: a command, or `quit`.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum Line {
    /// An engine command.
    Command(EngineCommand),
    /// End the program.
    Quit,
    /// An empty or comment line.
    Nothing,
}

/// The commands and their syntax, for `help` and error messages.
pub const HELP: &str = "calibrate | tpose | heading-reset | undo | cancel | mag | \
record start [DIR] | record stop | marker [LABEL] | identify [on|off] | \
assign [start|confirm|cancel] | subject save | quit";

/// Key hints in the engine's sentences (the TUI's words) and the same advice as stdin commands,
/// for the front-ends that read commands instead of keys (the headless monitor and `record`).
pub const KEY_HINTS: [(&str, &str); 9] = [
    (
        "(Enter keeps it, Esc discards it)",
        "(`assign confirm` keeps it, `assign cancel` discards it)",
    ),
    ("(Esc)", "(`cancel`)"),
    ("(r)", "(`record start`)"),
    ("(c)", "(`calibrate`)"),
    ("(press c)", "(send `calibrate`)"),
    ("(press c to calibrate)", "(send `calibrate`)"),
    (
        "press h for a heading reset",
        "send `heading-reset` for a heading reset",
    ),
    ("calibrate with c (", "calibrate with `calibrate` ("),
    ("guided assignment `a`", "guided assignment: `assign`"),
];

/// `text` with its key hints ([`KEY_HINTS`]) said as stdin commands.
pub fn with_stdin_commands(text: &str) -> String {
    KEY_HINTS
        .iter()
        .fold(text.to_string(), |t, (key, command)| {
            t.replace(key, command)
        })
}

/// Parse one stdin line (surrounding blanks ignored; `#` starts a comment line).
pub fn parse_line(line: &str) -> Result<Line, String> {
    let line = line.trim();
    if line.is_empty() || line.starts_with('#') {
        return Ok(Line::Nothing);
    }
    let (word, rest) = line
        .split_once(char::is_whitespace)
        .map_or((line, ""), |(w, r)| (w, r.trim()));
    let calibrate = |r| Ok(Line::Command(EngineCommand::Calibrate(r)));
    let no_args = |l: Result<Line, String>| {
        if rest.is_empty() {
            l
        } else {
            Err(format!("`{word}` takes no argument (got `{rest}`)"))
        }
    };
    match word {
        "calibrate" => no_args(calibrate(CalibrationRequest::Guided)),
        "tpose" => no_args(calibrate(CalibrationRequest::TPoseOnly)),
        "heading-reset" => no_args(calibrate(CalibrationRequest::HeadingReset)),
        "undo" => no_args(calibrate(CalibrationRequest::Undo)),
        "cancel" => no_args(calibrate(CalibrationRequest::Cancel)),
        "mag" => no_args(calibrate(CalibrationRequest::Magnetometer)),
        "quit" => no_args(Ok(Line::Quit)),
        "marker" => Ok(Line::Command(EngineCommand::Marker {
            label: (!rest.is_empty()).then(|| rest.to_string()),
        })),
        "record" => parse_record(rest),
        "identify" => parse_identify(rest),
        "assign" => parse_assign(rest),
        "subject" if rest == "save" => Ok(Line::Command(EngineCommand::SaveSubject)),
        "subject" => Err(format!("`subject {rest}`: expected `subject save`")),
        _ => Err(format!("unknown command `{word}` (commands: {HELP})")),
    }
}

fn parse_identify(rest: &str) -> Result<Line, String> {
    let switch = match rest {
        "" => Switch::Toggle,
        "on" => Switch::On,
        "off" => Switch::Off,
        _ => return Err(format!("`identify {rest}`: expected `identify [on|off]`")),
    };
    Ok(Line::Command(EngineCommand::Identify(switch)))
}

fn parse_assign(rest: &str) -> Result<Line, String> {
    let step = match rest {
        "" | "start" => AssignStep::Start,
        "confirm" => AssignStep::Confirm,
        "cancel" => AssignStep::Cancel,
        _ => {
            return Err(format!(
                "`assign {rest}`: expected `assign [start|confirm|cancel]`"
            ));
        }
    };
    Ok(Line::Command(EngineCommand::Assign(step)))
}

fn parse_record(rest: &str) -> Result<Line, String> {
    let (sub, arg) = rest
        .split_once(char::is_whitespace)
        .map_or((rest, ""), |(s, a)| (s, a.trim()));
    match (sub, arg) {
        ("start", "") => Ok(Line::Command(EngineCommand::RecordStart { dir: None })),
        ("start", dir) => Ok(Line::Command(EngineCommand::RecordStart {
            dir: Some(PathBuf::from(dir)),
        })),
        ("stop", "") => Ok(Line::Command(EngineCommand::RecordStop)),
        _ => Err(format!(
            "`record {rest}`: expected `record start [DIR]` or `record stop`"
        )),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_key_hint_becomes_a_command_that_parses() {
        for (key, command) in KEY_HINTS {
            let said = with_stdin_commands(&format!("x {key} y"));
            assert_eq!(said, format!("x {command} y"));
            let named: Vec<&str> = command.split('`').skip(1).step_by(2).collect();
            assert!(!named.is_empty(), "{command}");
            for c in named {
                assert!(
                    matches!(parse_line(c), Ok(Line::Command(_))),
                    "{key} → `{c}` is not a command"
                );
            }
        }
    }

    fn cmd(l: &str) -> EngineCommand {
        match parse_line(l) {
            Ok(Line::Command(c)) => c,
            other => panic!("{l}: {other:?}"),
        }
    }

    #[test]
    fn every_documented_command_parses() {
        use CalibrationRequest as R;
        assert_eq!(cmd("calibrate"), EngineCommand::Calibrate(R::Guided));
        assert_eq!(cmd("  tpose "), EngineCommand::Calibrate(R::TPoseOnly));
        assert_eq!(
            cmd("heading-reset"),
            EngineCommand::Calibrate(R::HeadingReset)
        );
        assert_eq!(cmd("undo"), EngineCommand::Calibrate(R::Undo));
        assert_eq!(cmd("cancel"), EngineCommand::Calibrate(R::Cancel));
        assert_eq!(cmd("mag"), EngineCommand::Calibrate(R::Magnetometer));
        assert_eq!(
            cmd("record start"),
            EngineCommand::RecordStart { dir: None }
        );
        assert_eq!(
            cmd("record start /tmp/a b"),
            EngineCommand::RecordStart {
                dir: Some("/tmp/a b".into())
            }
        );
        assert_eq!(cmd("record stop"), EngineCommand::RecordStop);
        assert_eq!(cmd("marker"), EngineCommand::Marker { label: None });
        assert_eq!(
            cmd("marker lift 1"),
            EngineCommand::Marker {
                label: Some("lift 1".into())
            }
        );
        assert_eq!(cmd("identify"), EngineCommand::Identify(Switch::Toggle));
        assert_eq!(cmd("identify on"), EngineCommand::Identify(Switch::On));
        assert_eq!(cmd("identify off"), EngineCommand::Identify(Switch::Off));
        assert_eq!(cmd("assign"), EngineCommand::Assign(AssignStep::Start));
        assert_eq!(
            cmd("assign start"),
            EngineCommand::Assign(AssignStep::Start)
        );
        assert_eq!(
            cmd("assign confirm"),
            EngineCommand::Assign(AssignStep::Confirm)
        );
        assert_eq!(
            cmd("assign cancel"),
            EngineCommand::Assign(AssignStep::Cancel)
        );
        assert_eq!(cmd("subject save"), EngineCommand::SaveSubject);
        assert_eq!(parse_line("quit"), Ok(Line::Quit));
        assert_eq!(parse_line(""), Ok(Line::Nothing));
        assert_eq!(parse_line("# note"), Ok(Line::Nothing));
    }

    #[test]
    fn mistakes_are_refused_with_the_reason() {
        for (line, want) in [
            ("calibrat", "unknown command `calibrat`"),
            ("calibrate now", "takes no argument"),
            ("record", "expected `record start"),
            ("record pause", "expected `record start"),
            ("record stop now", "expected `record start"),
            ("quit please", "takes no argument"),
            ("identify maybe", "expected `identify [on|off]`"),
            ("assign now", "expected `assign [start|confirm|cancel]`"),
            ("subject", "expected `subject save`"),
            ("subject load x", "expected `subject save`"),
        ] {
            let e = parse_line(line).expect_err(line);
            assert!(e.contains(want), "{line}: {e}");
        }
    }
}
