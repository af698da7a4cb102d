//! The sensor set-up as the screen shows it: identify mode's highlighted board, the guided
//! assignment's steps and result, the subject profile, a restored calibration, and a set-up
//! mistake found after calibrating (arm boards swapped).
//!
//! Owns turning the status's set-up part into [`SetupView`] once per frame. Must not do I/O.

use super::App;
use crate::engine::status::{AssignmentState, Status};
use crate::setup::assign::{instruction, order};

/// How long a set-up mistake found after calibrating stays on screen, s.
pub const SETUP_WARNING_SHOWN_S: f64 = 10.0;

/// The board identify mode names.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct IdentifiedView {
    /// Device sensor id.
    pub id: u8,
    /// The segment it is mapped to, if any.
    pub segment: Option<String>,
    /// Its wiring slot (armcap firmware), e.g. `Wire ch1`.
    pub slot: Option<String>,
    /// Its rate when last moving, °/s.
    pub rate_dps: f64,
    /// Still moving (false while the name lingers).
    pub moving: bool,
}

/// An overlay of the set-up: a title, lines of detail, progress 0..1.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct SetupOverlay {
    /// Big instruction.
    pub title: String,
    /// Detail lines.
    pub lines: Vec<String>,
    /// Progress of the current step, 0..1 (`None`: no gauge).
    pub progress: Option<f64>,
}

/// Set-up state for the health pane, the header and the overlay.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct SetupView {
    /// Identify mode is on.
    pub identify_active: bool,
    /// The board identify mode names now.
    pub identified: Option<IdentifiedView>,
    /// What the set-up overlay shows (identify, the assignment, a set-up mistake), if anything.
    pub overlay: Option<SetupOverlay>,
    /// The subject profile in use.
    pub subject: Option<String>,
    /// The calibration in force was restored from the subject profile.
    pub calibration_restored: bool,
    /// Mapped sensors that have sent nothing since the source connected
    /// ([`crate::engine::Engine::absent_sensors`]).
    pub absent: Vec<AbsentView>,
}

/// A mapped sensor that never streamed, as the health pane's bottom line names it.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct AbsentView {
    /// Device sensor id.
    pub id: u8,
    /// The segment it is mapped to.
    pub segment: String,
    /// The whole warning sentence (as on stderr and in the headless JSON).
    pub sentence: String,
}

impl App {
    /// Refresh the set-up view from the status `s`.
    pub(super) fn refresh_setup(&mut self, s: &Status) {
        let st = &s.setup;
        let identified = st.identify.as_ref().and_then(|i| {
            Some(IdentifiedView {
                id: i.sensor?,
                segment: i.segment.map(|seg| seg.to_string()),
                slot: i.slot.clone(),
                rate_dps: i.rate_dps.unwrap_or(0.0),
                moving: i.moving,
            })
        });
        let overlay = assignment_overlay(s)
            .or_else(|| setup_warning(s))
            .or_else(|| {
                st.identify
                    .is_some()
                    .then(|| identify_overlay(identified.as_ref()))
            });
        self.setup = SetupView {
            identify_active: st.identify.is_some(),
            identified,
            overlay,
            subject: st.subject.clone(),
            calibration_restored: st.calibration_restored,
            absent: st
                .absent
                .iter()
                .map(|a| AbsentView {
                    id: a.id,
                    segment: a.segment.to_string(),
                    sentence: a.sentence.clone(),
                })
                .collect(),
        };
    }
}

/// The wiring slot of sensor `id`, from the status.
fn slot_label(s: &Status, id: u8) -> Option<String> {
    s.sensors.values().find(|h| h.id == id)?.slot.clone()
}

/// The segment sensor `id` is mapped to now.
fn segment_of(s: &Status, id: u8) -> Option<String> {
    let seg = s.sensors.values().find(|h| h.id == id)?.segment?;
    Some(seg.to_string())
}

fn identify_overlay(named: Option<&IdentifiedView>) -> SetupOverlay {
    let line = match named {
        Some(n) => {
            let what: Vec<&str> = [n.segment.as_deref(), n.slot.as_deref()]
                .into_iter()
                .flatten()
                .collect();
            let state = if n.moving { "moving" } else { "was moving" };
            format!(
                "sensor {} ({}) {state}, {:.0} °/s",
                n.id,
                if what.is_empty() {
                    "unmapped".to_string()
                } else {
                    what.join(", ")
                },
                n.rate_dps
            )
        }
        None => "no board is being moved".into(),
    };
    SetupOverlay {
        title: "Identify: shake or tap a board".into(),
        lines: vec![line, "i or Esc ends identify".into()],
        progress: None,
    }
}

fn assignment_overlay(s: &Status) -> Option<SetupOverlay> {
    let a = &s.setup.assignment;
    match a.state {
        AssignmentState::Idle => None,
        AssignmentState::Running => {
            let segment = a.step?;
            let threshold = crate::setup::IdentifySettings::DEFAULT.threshold_dps;
            let moving: Vec<String> = a
                .rates
                .iter()
                .filter(|(_, r)| *r > threshold)
                .map(|(id, r)| {
                    format!(
                        "{id} ({}) {r:.0} °/s",
                        segment_of(s, *id).unwrap_or_else(|| "unmapped".into())
                    )
                })
                .collect();
            let moving = if moving.is_empty() {
                "nothing moving yet".to_string()
            } else {
                format!("moving: sensor {}", moving.join(", "))
            };
            let phase = if a.measuring {
                "measuring"
            } else {
                "get ready"
            };
            Some(SetupOverlay {
                title: format!(
                    "Sensor assignment {}/{}: move the {}",
                    a.step_index.unwrap_or(0) + 1,
                    order(s.calibration.side).len(),
                    segment.label()
                ),
                lines: vec![
                    format!("{} ({phase})", instruction(segment)),
                    moving,
                    "Esc cancels".into(),
                ],
                progress: Some(a.progress),
            })
        }
        AssignmentState::Proposed => {
            let mut lines: Vec<String> = a
                .proposal
                .iter()
                .flatten()
                .map(|&(seg, id)| {
                    let mut what = vec![format!("{seg}: sensor {id}")];
                    what.extend(slot_label(s, id));
                    match segment_of(s, id) {
                        Some(n) if n == seg.to_string() => {}
                        Some(n) => what.push(format!("now {n}")),
                        None => what.push("now unmapped".into()),
                    }
                    what.join(" · ")
                })
                .collect();
            lines.push("Enter keeps it (and saves it for the subject), Esc discards it".into());
            Some(SetupOverlay {
                title: "Sensor assignment learnt".into(),
                lines,
                progress: None,
            })
        }
        AssignmentState::Failed => Some(SetupOverlay {
            title: "Sensor assignment failed".into(),
            lines: vec![
                a.message.clone().unwrap_or_default(),
                "a runs it again, Esc closes".into(),
            ],
            progress: None,
        }),
    }
}

/// A set-up mistake the motion check found in the calibration in force, for a while after.
fn setup_warning(s: &Status) -> Option<SetupOverlay> {
    let fault = s.setup.fault.as_ref()?;
    if fault.age_s > SETUP_WARNING_SHOWN_S {
        return None;
    }
    Some(SetupOverlay {
        title: "Check the sensors".into(),
        lines: vec![fault.message.clone()],
        progress: None,
    })
}
