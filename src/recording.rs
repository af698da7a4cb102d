//! Recording, replay, export and live streaming out.
//!
//! Owns the session directory format (see `docs/FORMATS.md`): [`session`] writes and reads it,
//! [`writer`] runs the writer on its own thread behind a bounded queue so acquisition never
//! waits for the disk, [`offline`] re-solves calibrations from pose times, and [`csv`],
//! [`bvh`], [`sto`], [`mot`] turn the engine's output frames into the files of spreadsheets and
//! the motion-capture and biomechanics tools, with [`osim`] the OpenSim model those files fit;
//! [`rom`] sums a session up as each angle's range of motion.
//! [`osc`] streams live values out over UDP. Replay and export drive the session engine
//! ([`crate::engine`]).
//!
//! Must not touch the terminal, the serial port or decoding: bytes and decoded samples come in
//! from [`crate::acquisition`], geometry comes from [`crate::kinematics`]. File writers here are
//! pure functions of their inputs (same input, same bytes).

pub mod bvh;
pub mod csv;
pub mod mot;
pub mod offline;
pub mod osc;
pub mod osim;
pub mod rom;
pub mod session;
pub mod sto;
pub mod writer;

use std::path::PathBuf;

/// Everything that can go wrong reading or writing a session.
#[derive(Debug, thiserror::Error)]
pub enum RecordingError {
    /// An operating-system error on a named file or directory.
    #[error("{}: {cause}", path.display())]
    Io {
        /// The file or directory concerned.
        path: PathBuf,
        /// The underlying error.
        cause: std::io::Error,
    },
    /// The session directory does not exist.
    #[error("{}: does not exist", path.display())]
    Missing {
        /// The path given.
        path: PathBuf,
    },
    /// The directory has no `meta.json`.
    #[error("{}: not an armcap session (no meta.json)", path.display())]
    NotASession {
        /// The directory.
        path: PathBuf,
    },
    /// The directory already holds a session; recordings are never overwritten.
    #[error("{}: already contains a session; choose a new directory", path.display())]
    AlreadyExists {
        /// The directory.
        path: PathBuf,
    },
    /// A file's content does not parse.
    #[error("{}:{line}: {reason}", path.display())]
    Parse {
        /// The file.
        path: PathBuf,
        /// 1-based line (0 when the whole file is concerned).
        line: usize,
        /// What is wrong.
        reason: String,
    },
    /// A calibration pose could not be captured or solved.
    #[error("calibration {pose}@{t_s:.3}: {reason}")]
    Calibration {
        /// Pose name.
        pose: String,
        /// Session time of the pose, seconds.
        t_s: f64,
        /// Why it failed.
        reason: String,
        /// The sample that moved most, when the subject was not still: its segment and time.
        moved: Option<(crate::kinematics::BodySegment, f64)>,
    },
    /// `meta.json` holds a value that cannot be trusted (the field and the way past it named).
    #[error("meta.json: {reason}")]
    BadMeta {
        /// What is wrong and what to do.
        reason: String,
    },
    /// The input cannot produce the requested output (e.g. no calibration for joint angles).
    #[error("{0}")]
    Unsupported(String),
}

impl RecordingError {
    /// Wrap an I/O error with the path it concerns.
    pub fn io(path: impl Into<PathBuf>, source: std::io::Error) -> Self {
        RecordingError::Io {
            path: path.into(),
            cause: source,
        }
    }
}
