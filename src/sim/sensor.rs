//! One simulated board: where it sits on the body, its wire id and bus slot, its mounting on
//! the segment, its DMP-like private heading and its magnetometer distortion, drawn from the
//! simulator's seed.
//!
//! Owns the per-board constants. Must not touch the pose, the wire encoding or the noise of a
//! sample.

use glam::{DMat3, DQuat, DVec3};

use super::SimSettings;
use super::rng::Rng;
use crate::protocol::BusSlot;

/// One simulated sensor: which arm's pose carries it and on which of that arm's segments, its
/// wire id, mounting and (DMP-like) private heading.
#[derive(Clone, Debug)]
pub(super) struct SimSensor {
    /// Wire id.
    pub id: u8,
    /// The simulated arm whose pose carries it (0 = the first; the torso board is on it).
    pub arm: usize,
    /// Its segment in that arm's pose: 0 torso, 1 upper arm, 2 forearm.
    pub segment: usize,
    /// Sensor frame → segment frame.
    pub mounting: DQuat,
    /// Extra heading of this sensor's DMP earth frame about earth z, radians.
    pub heading_offset_rad: f64,
    /// Next sample sequence number.
    pub seq: u16,
    /// Time of its next sample, s.
    pub next_t_s: f64,
    /// Magnetometer distortion: raw = soft · true + hard, µT.
    pub mag_soft: DMat3,
    /// Hard-iron offset, µT.
    pub mag_hard_ut: DVec3,
}

/// Where on the body a new sensor sits and how it is staggered in time.
#[derive(Clone, Copy, Debug)]
pub(super) struct Placement {
    /// Wire id.
    pub id: u8,
    /// Simulated arm (see [`SimSensor::arm`]).
    pub arm: usize,
    /// Segment in that arm (see [`SimSensor::segment`]).
    pub segment: usize,
    /// Its position among all the sensors (staggers the sample times).
    pub index: usize,
    /// How many sensors there are.
    pub count: usize,
}

/// A sensor placed at `at` with its mounting, heading and magnetometer distortion drawn from
/// `rng`, sampling at `rate` Hz.
pub(super) fn new_sensor(
    settings: &SimSettings,
    rng: &mut Rng,
    at: Placement,
    rate: f64,
) -> SimSensor {
    // The torso board lies flat on the sternum, chip side out: sensor +z = anterior.
    let mounting = if at.segment == 0 {
        DQuat::from_rotation_arc(DVec3::Z, DVec3::X)
            * DQuat::from_rotation_z(rng.uniform() * std::f64::consts::TAU)
    } else {
        random_rotation(rng)
    };
    let k = settings.mag_distortion.clamp(0.0, 1.0);
    let mut v = || DVec3::new(rng.normal(), rng.normal(), rng.normal());
    let (a, b) = (v(), v());
    let soft = DMat3::IDENTITY
        + DMat3::from_cols(a, b, a.cross(b) * 0.1) * (0.05 * k)
        + DMat3::from_cols(a, b, a.cross(b) * 0.1).transpose() * (0.05 * k);
    let hard = v().normalize_or_zero() * (20.0 * k);
    SimSensor {
        id: at.id,
        arm: at.arm,
        segment: at.segment,
        mounting,
        heading_offset_rad: (rng.uniform() - 0.5) * std::f64::consts::TAU,
        seq: (rng.next_u64() & 0xFFFF) as u16,
        next_t_s: at.index as f64 / (at.count as f64 * rate),
        mag_soft: soft,
        mag_hard_ut: hard,
    }
}

fn random_rotation(rng: &mut Rng) -> DQuat {
    let q = DQuat::from_xyzw(rng.normal(), rng.normal(), rng.normal(), rng.normal());
    if q.length() < 1e-6 {
        DQuat::IDENTITY
    } else {
        q.normalize()
    }
}

/// Where the board with wire id `id` is wired. Three boards, as on the armcap firmware's
/// default `SENSOR_TABLE`: id 0 on `Wire` channel 0, id 1 alone on `Wire1`, id 2 on `Wire`
/// channel 1 (further ids on further channels). Five boards (both arms), as its five-sensor
/// table: every board behind the multiplexer on `Wire`, channel = id.
pub(super) fn default_slot(id: u8, five: bool) -> BusSlot {
    let (bus, mux_channel) = match id {
        n if five => (0, Some(n)),
        0 => (0, Some(0)),
        1 => (1, None),
        n => (0, Some(n - 1)),
    };
    BusSlot { bus, mux_channel }
}
