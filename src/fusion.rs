//! Host-side sensor fusion: AHRS filters turning raw gyro/accel/mag into orientation.
//!
//! Owns the real-time filter ([`Filter`], VQF design), its [`Settings`] and [`FilterStatus`],
//! the offline (forward + backward) estimator, magnetometer ellipsoid calibration, raw-sample
//! CSV reading and the BROAD error metric. Pure code with injected time: no threads, no
//! terminal, no clocks. Must not touch kinematics conventions (it uses
//! [`crate::kinematics::quat_from_wxyz`] / [`crate::kinematics::quat_to_wxyz`] for file order).
//!
//! Frames: the output quaternion q maps sensor vectors into the earth frame,
//! `v_earth = q · v_sensor · q⁻¹`; earth is ENU (x east, y magnetic north, z up) in 9D and
//! z-up with an arbitrary constant heading in 6D.

pub mod bias;
pub mod broad;
pub mod filter;
pub mod heading;
pub mod lowpass;
pub mod magcal;
pub mod metric;
pub mod nonfinite;
pub mod offline;
pub mod rest;
pub mod samples;
pub mod settings;
pub mod status;
pub mod validity;

use serde::{Deserialize, Serialize};

pub use filter::Filter;
pub use settings::Settings;
pub use status::{FilterState, FilterStatus, FlagClock};

/// A host filter's whole state, as a recording stores it when it starts, so that a replay's
/// filter continues exactly where the live one was (`events.jsonl` kind `start`).
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct FilterSeed {
    /// Device sensor id.
    pub sensor_id: u8,
    /// Host time of the last sample the filter took, s (for the next step's dt).
    pub last_t_s: Option<f64>,
    /// The filter.
    pub filter: Filter,
}

/// Where a sensor's orientation comes from (per sensor, in config).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize, clap::ValueEnum)]
#[serde(rename_all = "kebab-case")]
pub enum Mode {
    /// Pass the board's (DMP) quaternion through.
    #[default]
    Board,
    /// Host filter from gyro + accel: z up, heading drifts only with residual gyro bias.
    #[serde(rename = "host-6d")]
    #[value(name = "host-6d")]
    Host6d,
    /// Host filter from gyro + accel + magnetometer: ENU with magnetic north.
    #[serde(rename = "host-9d")]
    #[value(name = "host-9d")]
    Host9d,
}

impl Mode {
    /// The config and command-line name: `board`, `host-6d`, `host-9d`.
    pub fn name(self) -> &'static str {
        match self {
            Mode::Board => "board",
            Mode::Host6d => "host-6d",
            Mode::Host9d => "host-9d",
        }
    }
}

impl std::fmt::Display for Mode {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

#[cfg(test)]
mod tests {
    use super::Mode;

    #[test]
    fn mode_names_in_config_are_kebab_case() {
        for (mode, name) in [
            (Mode::Board, "\"board\""),
            (Mode::Host6d, "\"host-6d\""),
            (Mode::Host9d, "\"host-9d\""),
        ] {
            assert_eq!(serde_json::to_string(&mode).expect("serialises"), name);
            assert_eq!(serde_json::from_str::<Mode>(name).expect("parses"), mode);
        }
    }
}
