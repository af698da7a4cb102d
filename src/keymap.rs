//! The monitor's keymap: a pure function from a key press to an [`Action`].
//!
//! Owns which key does what (and the help text derived from the same table). Must not touch
//! state or the terminal. Letters match either case, so Caps Lock and layouts with shifted
//! letters still work; everything is reachable without a mouse.

use ratatui::crossterm::event::{KeyCode, KeyEvent, KeyEventKind, KeyModifiers};

/// Something the user asked for.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Action {
    /// Leave the monitor.
    Quit,
    /// Guided T-pose + N-pose calibration.
    StartGuidedCalibration,
    /// T-pose-only calibration.
    StartTPoseCalibration,
    /// Re-solve headings only from a fresh T-pose.
    StartHeadingReset,
    /// Undo the last calibration.
    UndoCalibration,
    /// Cancel the running calibration, close an overlay.
    Cancel,
    /// Next stick-figure view (front → side → top → 3D).
    CycleView,
    /// Orbit the 3D view: azimuth and elevation steps (degrees).
    Orbit {
        /// Azimuth step, degrees.
        azimuth_deg: i16,
        /// Elevation step, degrees.
        elevation_deg: i16,
    },
    /// Start or stop recording.
    ToggleRecording,
    /// Put a user marker into the recording.
    Marker,
    /// Guided magnetometer calibration.
    StartMagCalibration,
    /// Freeze/unfreeze the display (acquisition goes on).
    ToggleFreeze,
    /// Reset the range-of-motion min/max.
    ResetRangeOfMotion,
    /// Show/hide the log pane.
    ToggleLog,
    /// Show/hide the help overlay.
    ToggleHelp,
    /// Replay: pause or resume.
    ReplayPause,
    /// Replay: change speed (×2 up, ÷2 down).
    ReplaySpeed {
        /// True for faster.
        faster: bool,
    },
    /// Replay: jump by this many seconds.
    ReplaySeek {
        /// Signed jump, s.
        by_s: i16,
    },
    /// Replay: jump to the next (`true`) or previous marker.
    ReplayMarker {
        /// True for the next marker.
        next: bool,
    },
    /// Identify mode on/off: the board being moved or tapped lights up.
    ToggleIdentify,
    /// Guided sensor assignment (move upper arm, forearm, torso).
    StartAssignment,
    /// Keep the assignment just learnt (write it to the subject profile).
    ConfirmAssignment,
    /// Save the subject profile now (`--subject`).
    SaveSubject,
}

/// Replay seek step, seconds.
const SEEK_STEP_S: i16 = 10;

/// Orbit step per arrow press, degrees.
const ORBIT_STEP_DEG: i16 = 15;

/// When a key applies: always, only on a live source, or only while replaying a recording.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum KeyContext {
    /// Live and replay.
    Always,
    /// Only on a live source (recording, the magnetometer calibration).
    Live,
    /// Only with `--replay DIR`.
    Replay,
}

impl KeyContext {
    /// True if a key of this context works in a replay (`replay`) or on a live source.
    pub fn applies(self, replay: bool) -> bool {
        match self {
            KeyContext::Always => true,
            KeyContext::Live => !replay,
            KeyContext::Replay => replay,
        }
    }
}

/// One row of the key help: the footer and the help overlay are both generated from
/// [`HELP`], so a key cannot be bound without being documented.
#[derive(Clone, Copy, Debug)]
pub struct KeyHelp {
    /// What to press, as the help shows it (`c`, `Space`, `arrows`).
    pub keys: &'static str,
    /// The footer's compact key glyph (`␣` for Space, `←→↑↓` for the arrows).
    pub glyph: &'static str,
    /// The footer's one- or two-word label.
    pub short: &'static str,
    /// The help overlay's full sentence.
    pub long: &'static str,
    /// Footer rank: lower ranks are shown first when the line is short of room (0 = always).
    pub rank: u8,
    /// Footer rank while recording, when it differs (the marker key matters then).
    pub rank_recording: Option<u8>,
    /// When it applies.
    pub context: KeyContext,
    /// One key press that triggers it (the table test checks it does).
    pub example: KeyCode,
}

const fn key(
    keys: &'static str,
    glyph: &'static str,
    short: &'static str,
    long: &'static str,
    rank: u8,
    example: KeyCode,
) -> KeyHelp {
    KeyHelp {
        keys,
        glyph,
        short,
        long,
        rank,
        rank_recording: None,
        context: KeyContext::Always,
        example,
    }
}

const fn replay_key(
    keys: &'static str,
    glyph: &'static str,
    short: &'static str,
    long: &'static str,
    rank: u8,
    example: KeyCode,
) -> KeyHelp {
    KeyHelp {
        keys,
        glyph,
        short,
        long,
        rank,
        rank_recording: None,
        context: KeyContext::Replay,
        example,
    }
}

/// Keys and what they do, for the footer, the help overlay and README (same order as
/// [`action_for`]).
pub const HELP: &[KeyHelp] = &[
    key(
        "c",
        "c",
        "calibrate",
        "guided calibration: T-pose, then N-pose",
        1,
        KeyCode::Char('c'),
    ),
    key(
        "t",
        "t",
        "T-pose",
        "T-pose-only calibration (for shared headings; asks first when headings are independent)",
        4,
        KeyCode::Char('t'),
    ),
    key(
        "h",
        "h",
        "heading",
        "heading reset from a fresh T-pose (keeps mountings)",
        4,
        KeyCode::Char('h'),
    ),
    key(
        "u",
        "u",
        "undo",
        "undo the last calibration",
        5,
        KeyCode::Char('u'),
    ),
    key(
        "Esc",
        "Esc",
        "cancel",
        "cancel calibration / close overlay",
        8,
        KeyCode::Esc,
    ),
    key(
        "v",
        "v",
        "view",
        "cycle view: front, side, top, 3D",
        5,
        KeyCode::Char('v'),
    ),
    key(
        "arrows",
        "←→↑↓",
        "orbit",
        "orbit the 3D view",
        7,
        KeyCode::Left,
    ),
    KeyHelp {
        context: KeyContext::Live,
        ..key(
            "r",
            "r",
            "rec",
            "start/stop recording",
            2,
            KeyCode::Char('r'),
        )
    },
    KeyHelp {
        context: KeyContext::Live,
        rank_recording: Some(2),
        ..key(
            "m",
            "m",
            "marker",
            "marker in the recording",
            6,
            KeyCode::Char('m'),
        )
    },
    KeyHelp {
        context: KeyContext::Live,
        ..key(
            "M",
            "M",
            "mag cal",
            "magnetometer calibration",
            7,
            KeyCode::Char('M'),
        )
    },
    key(
        "Space",
        "␣",
        "freeze",
        "freeze/unfreeze the display",
        2,
        KeyCode::Char(' '),
    ),
    key(
        "z",
        "z",
        "reset ROM",
        "reset range of motion",
        6,
        KeyCode::Char('z'),
    ),
    key(
        "l",
        "l",
        "log",
        "show/hide the log (small screens: in place of a pane)",
        3,
        KeyCode::Char('l'),
    ),
    key(
        "i",
        "i",
        "identify",
        "identify: the board being moved or tapped lights up",
        7,
        KeyCode::Char('i'),
    ),
    key(
        "a",
        "a",
        "assign",
        "assign sensors: move the upper arm, the forearm, lean the torso; Enter keeps it",
        7,
        KeyCode::Char('a'),
    ),
    key(
        "Enter",
        "⏎",
        "keep",
        "keep the assignment just proposed",
        9,
        KeyCode::Enter,
    ),
    key(
        "s",
        "s",
        "save subject",
        "save the subject profile (--subject NAME)",
        8,
        KeyCode::Char('s'),
    ),
    key("?", "?", "help", "this help", 0, KeyCode::Char('?')),
    replay_key(
        "p",
        "p",
        "pause",
        "replay: pause/resume",
        1,
        KeyCode::Char('p'),
    ),
    replay_key(
        "+ / -",
        "+/-",
        "speed",
        "replay: faster/slower",
        2,
        KeyCode::Char('+'),
    ),
    replay_key(
        "] / [",
        "]/[",
        "seek",
        "replay: +10 s / -10 s",
        2,
        KeyCode::Char(']'),
    ),
    replay_key(
        "n / b",
        "n/b",
        "markers",
        "replay: next/previous marker",
        3,
        KeyCode::Char('n'),
    ),
    key("q, Ctrl-C", "q", "quit", "quit", 0, KeyCode::Char('q')),
];

/// The action for a key press, if any. Key releases and repeats of non-arrow keys are ignored.
pub fn action_for(key: KeyEvent) -> Option<Action> {
    let orbit = |az: i16, el: i16| Action::Orbit {
        azimuth_deg: az * ORBIT_STEP_DEG,
        elevation_deg: el * ORBIT_STEP_DEG,
    };
    if key.kind == KeyEventKind::Release {
        return None;
    }
    if key.modifiers.contains(KeyModifiers::CONTROL) {
        return matches!(key.code, KeyCode::Char('c' | 'C')).then_some(Action::Quit);
    }
    let action = match key.code {
        KeyCode::Left => orbit(-1, 0),
        KeyCode::Right => orbit(1, 0),
        KeyCode::Up => orbit(0, 1),
        KeyCode::Down => orbit(0, -1),
        _ if key.kind == KeyEventKind::Repeat => return None,
        KeyCode::Esc => Action::Cancel,
        KeyCode::Enter => Action::ConfirmAssignment,
        KeyCode::Char(' ') => Action::ToggleFreeze,
        KeyCode::Char('?') => Action::ToggleHelp,
        KeyCode::Char('M') => Action::StartMagCalibration,
        KeyCode::Char('+' | '=') => Action::ReplaySpeed { faster: true },
        KeyCode::Char('-' | '_') => Action::ReplaySpeed { faster: false },
        KeyCode::Char(']') => Action::ReplaySeek { by_s: SEEK_STEP_S },
        KeyCode::Char('[') => Action::ReplaySeek { by_s: -SEEK_STEP_S },
        KeyCode::Char(c) => match c.to_ascii_lowercase() {
            'q' => Action::Quit,
            'c' => Action::StartGuidedCalibration,
            't' => Action::StartTPoseCalibration,
            'h' => Action::StartHeadingReset,
            'u' => Action::UndoCalibration,
            'v' => Action::CycleView,
            'r' => Action::ToggleRecording,
            'm' => Action::Marker,
            'z' => Action::ResetRangeOfMotion,
            'l' => Action::ToggleLog,
            'i' => Action::ToggleIdentify,
            'a' => Action::StartAssignment,
            's' => Action::SaveSubject,
            'p' => Action::ReplayPause,
            'n' => Action::ReplayMarker { next: true },
            'b' => Action::ReplayMarker { next: false },
            _ => return None,
        },
        _ => return None,
    };
    Some(action)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn press(code: KeyCode, modifiers: KeyModifiers) -> KeyEvent {
        KeyEvent::new(code, modifiers)
    }

    #[test]
    fn keymap_table() {
        use Action::*;
        let none = KeyModifiers::NONE;
        let shift = KeyModifiers::SHIFT;
        let o = |a, e| Orbit {
            azimuth_deg: a,
            elevation_deg: e,
        };
        let table: &[(KeyCode, KeyModifiers, Option<Action>)] = &[
            (KeyCode::Char('q'), none, Some(Quit)),
            (KeyCode::Char('Q'), shift, Some(Quit)),
            (KeyCode::Char('c'), KeyModifiers::CONTROL, Some(Quit)),
            (KeyCode::Char('x'), KeyModifiers::CONTROL, None),
            (KeyCode::Char('c'), none, Some(StartGuidedCalibration)),
            (KeyCode::Char('C'), shift, Some(StartGuidedCalibration)),
            (KeyCode::Char('t'), none, Some(StartTPoseCalibration)),
            (KeyCode::Char('h'), none, Some(StartHeadingReset)),
            (KeyCode::Char('u'), none, Some(UndoCalibration)),
            (KeyCode::Esc, none, Some(Cancel)),
            (KeyCode::Char('v'), none, Some(CycleView)),
            (KeyCode::Left, none, Some(o(-15, 0))),
            (KeyCode::Right, none, Some(o(15, 0))),
            (KeyCode::Up, none, Some(o(0, 15))),
            (KeyCode::Down, none, Some(o(0, -15))),
            (KeyCode::Char('r'), none, Some(ToggleRecording)),
            (KeyCode::Char('m'), none, Some(Marker)),
            (KeyCode::Char('M'), shift, Some(StartMagCalibration)),
            (KeyCode::Char(' '), none, Some(ToggleFreeze)),
            (KeyCode::Char('z'), none, Some(ResetRangeOfMotion)),
            (KeyCode::Char('l'), none, Some(ToggleLog)),
            (KeyCode::Char('?'), shift, Some(ToggleHelp)),
            (KeyCode::Char('p'), none, Some(ReplayPause)),
            (
                KeyCode::Char('+'),
                shift,
                Some(ReplaySpeed { faster: true }),
            ),
            (
                KeyCode::Char('-'),
                none,
                Some(ReplaySpeed { faster: false }),
            ),
            (KeyCode::Char(']'), none, Some(ReplaySeek { by_s: 10 })),
            (KeyCode::Char('['), none, Some(ReplaySeek { by_s: -10 })),
            (KeyCode::Char('n'), none, Some(ReplayMarker { next: true })),
            (KeyCode::Char('b'), none, Some(ReplayMarker { next: false })),
            (KeyCode::Char('i'), none, Some(ToggleIdentify)),
            (KeyCode::Char('a'), none, Some(StartAssignment)),
            (KeyCode::Enter, none, Some(ConfirmAssignment)),
            (KeyCode::Char('s'), none, Some(SaveSubject)),
            (KeyCode::Char('k'), none, None),
            (KeyCode::F(1), none, None),
        ];
        for (code, m, want) in table {
            assert_eq!(action_for(press(*code, *m)), *want, "{code:?} {m:?}");
        }
    }

    /// Every key with an action, as the terminal delivers it (letters in both cases).
    fn every_key() -> Vec<KeyEvent> {
        let mut codes: Vec<KeyCode> = (' '..='~').map(KeyCode::Char).collect();
        codes.extend([
            KeyCode::Left,
            KeyCode::Right,
            KeyCode::Up,
            KeyCode::Down,
            KeyCode::Esc,
            KeyCode::Enter,
            KeyCode::Tab,
            KeyCode::Backspace,
        ]);
        codes.extend((1..=12).map(KeyCode::F));
        codes
            .into_iter()
            .map(|c| press(c, KeyModifiers::NONE))
            .collect()
    }

    #[test]
    fn the_help_documents_every_bound_key_and_each_example_is_bound() {
        use std::mem::discriminant;
        for h in HELP {
            assert!(
                action_for(press(h.example, KeyModifiers::NONE)).is_some(),
                "{}: its example key does nothing",
                h.keys
            );
        }
        for k in every_key() {
            let Some(a) = action_for(k) else { continue };
            let documented = HELP.iter().any(|h| {
                action_for(press(h.example, KeyModifiers::NONE))
                    .is_some_and(|e| discriminant(&e) == discriminant(&a))
            });
            assert!(documented, "{:?} gives {a:?}, which the help omits", k.code);
        }
        let replay: Vec<_> = HELP
            .iter()
            .filter(|h| h.context == KeyContext::Replay)
            .map(|h| action_for(press(h.example, KeyModifiers::NONE)))
            .collect();
        assert!(replay.iter().all(|a| matches!(
            a,
            Some(
                Action::ReplayPause
                    | Action::ReplaySpeed { .. }
                    | Action::ReplaySeek { .. }
                    | Action::ReplayMarker { .. }
            )
        )));
    }

    #[test]
    fn releases_and_repeats_do_nothing_but_arrows_repeat() {
        let mut k = press(KeyCode::Char('c'), KeyModifiers::NONE);
        k.kind = KeyEventKind::Release;
        assert_eq!(action_for(k), None);
        k.kind = KeyEventKind::Repeat;
        assert_eq!(action_for(k), None);
        let mut a = press(KeyCode::Left, KeyModifiers::NONE);
        a.kind = KeyEventKind::Repeat;
        assert!(action_for(a).is_some());
    }
}
