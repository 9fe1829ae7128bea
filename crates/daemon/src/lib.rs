//! # ankled: the prosthesis controller daemon, its simulator and the main job
//!
//! * [`controller`]: the pure controller, `Controller::step(t, &SensorFrame) -> (CommandFrame,
//!   StatusFrame)`, wrapping the cores (knee-core state machine, ankle-core MACCEPA inverse).
//! * [`safety`]: sensor checks and the latched safe state.
//! * [`daemon`]: `ankled run` — the 1 kHz real-time thread, iceoryx2 ports, systemd notify.
//! * [`sim`]: `ankle-sim` — the simulated prosthesis behind the same services.
//! * [`walk`]: `ankled walk` — the main job: both processes, scored against ground truth.
//! * [`config`], [`transport`], [`rt`], [`histogram`], [`spsc`], [`notify`]: plumbing.

pub mod config;
pub mod histogram;
pub mod notify;
pub mod rt;
pub mod spsc;
pub mod transport;
