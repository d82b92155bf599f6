//! reckon-sim: seeded simulation of an Ackermann vehicle and its sensors.
//!
//! - [`scenario`]: scenario TOML (DESIGN §4) with validation; [`Scenario::builtin`],
//!   [`builtin_scenarios`], [`load_scenario`].
//! - [`driver`]: timed commands and pure-pursuit path following.
//! - [`imu`]: IMU grade profiles and the full error model, AHRS orientation.
//! - [`allan`]: overlapping Allan deviation and model curves.
//! - [`sim`]: the event-driven loop producing the topics of DESIGN §5 ([`simulate`],
//!   [`simulate_into`], [`simulate_until`]: a run's first seconds).
//!
//! Vehicle physics and wheel odometry live in `reckon-vehicle`.

pub mod allan;
pub mod builtin;
pub mod driver;
pub mod imu;
pub mod scenario;
pub mod sim;

pub use builtin::builtin_scenarios;
pub use scenario::{Scenario, ScenarioError, load_scenario};
pub use sim::{SimSummary, Simulation, simulate, simulate_into, simulate_until};
