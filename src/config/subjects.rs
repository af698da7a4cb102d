//! Subject profiles: one TOML file per subject on the XDG data path
//! (`$XDG_DATA_HOME/armcap/subjects/NAME.toml`, else `~/.local/share/armcap/subjects/NAME.toml`)
//! holding what a restart must not forget — the instrumented side, the segment lengths, which
//! sensor id is on which segment, and the last calibration with when it was made and how good
//! it was.
//!
//! Owns the file format, the name rule and reading/writing (atomically: temp file + rename).
//! Applying a profile is the front-end's ([`crate::commands::args`]) and the engine's
//! ([`crate::engine::Engine::set_subject`]).

use std::path::{Path, PathBuf};

use crate::calibration::Calibration;
use crate::kinematics::{Arms, BodySegment, Side};

/// Directory of the profiles inside the armcap data directory.
const DIR_NAME: &str = "subjects";
/// Longest subject name, characters.
const MAX_NAME_CHARS: usize = 64;

/// One `[[sensor]]` entry of a profile: which sensor id is on which segment.
#[derive(Clone, Debug, PartialEq, Eq, serde::Deserialize, serde::Serialize)]
#[serde(deny_unknown_fields)]
pub struct AssignedSensor {
    /// Sensor id as the device sends it.
    pub id: u8,
    /// `torso`, `upper_arm`, `forearm`; with both arms `upper_arm_right`, ….
    pub segment: BodySegment,
}

/// The last calibration of a subject, with its time.
#[derive(Clone, Debug, PartialEq, serde::Deserialize, serde::Serialize)]
#[serde(deny_unknown_fields)]
pub struct SavedCalibration {
    /// When it was made, UTC, RFC 3339.
    pub made_utc: String,
    /// When it was made, seconds since the Unix epoch.
    pub made_unix_s: f64,
    /// Its quality in one line, as the monitor showed it.
    pub quality: String,
    /// The solve itself (mountings, headings, side, heading mode, quality figures).
    pub calibration: Calibration,
}

/// A subject profile; see the module docs.
#[derive(Clone, Debug, PartialEq, serde::Deserialize, serde::Serialize)]
#[serde(deny_unknown_fields)]
pub struct SubjectProfile {
    /// The subject's name (the file's name without `.toml`).
    pub name: String,
    /// The instrumented arm (with both arms: `right`, and `arms` says both).
    pub side: Side,
    /// `both` when both arms are instrumented; absent for one arm.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub arms: Option<Arms>,
    /// Segment lengths L1..L4, metres (sternum→neck, neck→shoulder, upper arm, forearm): the
    /// one arm's, or the right arm's; stored to 0.1 mm ([`rounded_lengths`]).
    #[serde(serialize_with = "stored_lengths")]
    pub segments_m: [f64; 4],
    /// With both arms, the left arm's L1..L4, metres.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub segments_left_m: Option<[f64; 4]>,
    /// Which sensor id is on which segment (empty: the configuration's map).
    #[serde(default, rename = "sensor")]
    pub sensors: Vec<AssignedSensor>,
    /// The last calibration, if one was made.
    #[serde(default)]
    pub calibration: Option<SavedCalibration>,
}

/// Steps per metre segment lengths are stored to (0.1 mm: lengths from `--height` are
/// products like 0.16463999999999995, which a file should say as 0.1646).
pub const LENGTH_STEPS_PER_M: f64 = 1e4;

/// `lengths` rounded to 1 / [`LENGTH_STEPS_PER_M`]: what a profile stores. Dividing the whole
/// number of steps gives the double nearest the short decimal, so it prints as that decimal
/// and rounds to itself again (a saved profile reads back and saves unchanged).
pub fn rounded_lengths(lengths: [f64; 4]) -> [f64; 4] {
    lengths.map(|l| (l * LENGTH_STEPS_PER_M).round() / LENGTH_STEPS_PER_M)
}

fn stored_lengths<S: serde::Serializer>(l: &[f64; 4], s: S) -> Result<S::Ok, S::Error> {
    serde::Serialize::serialize(&rounded_lengths(*l), s)
}

impl SubjectProfile {
    /// A new profile named `name` for a one-arm body and sensor map (see
    /// [`SubjectProfile::for_body`] for both arms).
    pub fn new(name: &str, side: Side, segments_m: [f64; 4], map: &[(u8, BodySegment)]) -> Self {
        SubjectProfile {
            name: name.to_string(),
            side,
            arms: None,
            segments_m: rounded_lengths(segments_m),
            segments_left_m: None,
            sensors: map
                .iter()
                .map(|&(id, segment)| AssignedSensor { id, segment })
                .collect(),
            calibration: None,
        }
    }

    /// A new profile named `name` for the body of `body` (its arms and lengths) and `map`.
    pub fn for_body(
        name: &str,
        body: &crate::config::BodyConfig,
        map: &[(u8, BodySegment)],
    ) -> Self {
        let mut p = SubjectProfile::new(name, body.side, body.segments_m, map);
        if body.arms() == Arms::Both {
            p.arms = Some(Arms::Both);
            p.side = Side::Right;
            p.segments_left_m = Some(rounded_lengths(body.left_lengths_m()));
        }
        p
    }

    /// Which arms the subject has instrumented.
    pub fn arms(&self) -> Arms {
        match self.arms {
            Some(Arms::Both) => Arms::Both,
            _ => Arms::one(self.side),
        }
    }

    /// The sensor map as (id, segment).
    pub fn map(&self) -> Vec<(u8, BodySegment)> {
        self.sensors.iter().map(|s| (s.id, s.segment)).collect()
    }
}

/// Check a subject name: 1–64 of `A–Z a–z 0–9 . _ -`, not starting with `.` (it becomes a
/// file name: no paths, no hidden files).
pub fn check_name(name: &str) -> Result<(), String> {
    let ok_chars = name
        .chars()
        .all(|c| c.is_ascii_alphanumeric() || matches!(c, '.' | '_' | '-'));
    let len = name.chars().count();
    if ok_chars && (1..=MAX_NAME_CHARS).contains(&len) && !name.starts_with('.') {
        Ok(())
    } else {
        Err(format!(
            "subject name `{name}`: use 1–{MAX_NAME_CHARS} letters, digits, `.`, `_` or `-` \
             (not starting with `.`)"
        ))
    }
}

/// The profiles' directory, if the environment names a home.
pub fn subjects_dir() -> Option<PathBuf> {
    Some(super::data_dir()?.join(DIR_NAME))
}

/// The file of subject `name` in `dir`.
pub fn profile_path(dir: &Path, name: &str) -> PathBuf {
    dir.join(format!("{name}.toml"))
}

/// Read subject `name` from `dir`; `Ok(None)` if it has no profile yet.
pub fn load(dir: &Path, name: &str) -> Result<Option<SubjectProfile>, String> {
    check_name(name)?;
    let path = profile_path(dir, name);
    let raw = match std::fs::read_to_string(&path) {
        Ok(r) => r,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(None),
        Err(e) => return Err(format!("{}: {e}", path.display())),
    };
    let profile: SubjectProfile =
        toml::from_str(&raw).map_err(|e| format!("{}: {}", path.display(), e.message()))?;
    if profile.name != name {
        return Err(format!(
            "{}: the profile is named `{}`, not `{name}`",
            path.display(),
            profile.name
        ));
    }
    Ok(Some(profile))
}

/// Write `profile` into `dir` atomically (temp file + rename); returns the file written.
pub fn save(dir: &Path, profile: &SubjectProfile) -> Result<PathBuf, String> {
    check_name(&profile.name)?;
    let text = toml::to_string(profile).map_err(|e| format!("subject {}: {e}", profile.name))?;
    std::fs::create_dir_all(dir).map_err(|e| format!("{}: {e}", dir.display()))?;
    let path = profile_path(dir, &profile.name);
    let tmp = path.with_extension("toml.tmp");
    std::fs::write(&tmp, text).map_err(|e| format!("{}: {e}", tmp.display()))?;
    std::fs::rename(&tmp, &path).map_err(|e| format!("{}: {e}", path.display()))?;
    Ok(path)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_that_are_not_plain_file_names_are_refused() {
        for ok in ["anna", "P-07", "s1.left", "a_b"] {
            assert!(check_name(ok).is_ok(), "{ok}");
        }
        for bad in ["", ".hidden", "../x", "a/b", "a b", "ü", &"x".repeat(65)] {
            assert!(check_name(bad).is_err(), "{bad}");
        }
    }

    #[test]
    fn missing_profiles_are_none_and_bad_files_are_named() {
        let dir = tempfile::tempdir().expect("tempdir");
        assert_eq!(load(dir.path(), "anna"), Ok(None));
        let p = SubjectProfile::new("anna", Side::Left, [0.2, 0.2, 0.3, 0.25], &[]);
        let path = save(dir.path(), &p).expect("save");
        assert!(path.ends_with("anna.toml"), "{path:?}");
        assert_eq!(load(dir.path(), "anna"), Ok(Some(p)));
        std::fs::write(dir.path().join("bob.toml"), "name = \"bob\"\nheight = 2\n").expect("w");
        let e = load(dir.path(), "bob").expect_err("bad file");
        assert!(e.contains("bob.toml"), "{e}");
        std::fs::copy(&path, dir.path().join("carl.toml")).expect("copy");
        let e = load(dir.path(), "carl").expect_err("renamed file");
        assert!(e.contains("named `anna`"), "{e}");
    }
}
