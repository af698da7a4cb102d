//! armcap: upper-limb 3D motion capture from inertial sensors, in a terminal.
//!
//! Module map (the domain never imports the UI):
//!
//! | module | owns |
//! |---|---|
//! | [`engine`] | the session engine every front-end drives: source events → the chain → output frames → sinks; the calibration lifecycle, health, set-up; its one status every reader reads |
//! | [`pipeline`] | the signal chain: per-sensor orientation → heading correction → the calibration it is given → kinematics |
//! | [`protocol`] | wire formats: pure incremental decoders (and the frame encoder) |
//! | [`acquisition`] | sources (serial port, simulator, replay), health counters, the acquisition thread |
//! | [`sim`] | the built-in simulated subject: motion script, body geometry, skin, sensor model, wire bytes |
//! | [`fusion`] | host-side AHRS filters turning raw gyro/accel/mag into orientation |
//! | [`calibration`] | pose capture state machine and the mounting/heading solves |
//! | [`setup`] | which board is which: angular rates, identify, guided sensor assignment |
//! | [`kinematics`] | conventions, body model, forward kinematics, joint angles |
//! | [`heading`] | magnetometer-free heading correction: the elbow's constraint, the shoulder's filter |
//! | [`input`] | rules for outside input: plausible sample times, numbers in messages (`1e300`) |
//! | [`recording`] | session writer/reader, exporters, live streaming out |
//! | [`lsl`] | Lab Streaming Layer outlet (native discovery and data protocol) |
//! | [`config`] | the validated configuration, layered CLI > file > defaults |
//! | [`cli`] | command-line interface and subcommand dispatch |
//! | [`commands`] | subcommand implementations (the binary's edges: files, ports, printing) |
//! | [`app`] | the monitor's state model and its update function (no terminal access) |
//! | [`keymap`] | pure key → action mapping |
//! | [`term`] | terminal init/restore, panic and signal hooks |
//! | [`ui`] | rendering of `&App` into a ratatui frame |

pub mod acquisition;
pub mod app;
pub mod calibration;
pub mod cli;
pub mod commands;
pub mod config;
pub mod engine;
pub mod fusion;
pub mod heading;
pub mod input;
pub mod keymap;
pub mod kinematics;
pub mod lsl;
pub mod pipeline;
pub mod protocol;
pub mod recording;
pub mod setup;
pub mod sim;
pub mod term;
pub mod ui;
