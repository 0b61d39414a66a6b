//! # draisine-drivers
//!
//! The robot: a CAN transport (SocketCAN, an emulated bus, candump files), CANopen and
//! CiA 402 drives, IMU and encoders, and the robot [`Plant`](draisine_engine::Plant);
//! a robot emulator for tests and `draisine run --emulate`.
//!
//! Layers, bottom up:
//! - [`frame`], [`transport`]: frames and the [`transport::CanBus`] trait with its
//!   backends;
//! - [`canopen`]: CiA 301 services (NMT, SDO, PDO, SYNC, heartbeat, EMCY);
//! - [`cia402`]: the drive profile's state machine, statusword and controlword;
//! - [`bus`]: the robot file's `bus` section (CANopen layouts) and its nodes, what the
//!   mission checks may fault ([`bus::BusNodes`]);
//! - [`config`]: the `bus` section checked and compiled;
//! - [`fault`], [`geometry`]: the emulated faults and the steering geometry the plant
//!   and the emulator share (so imports point one way: plant and emulator down to them);
//! - [`plant`]: [`plant::RobotPlant`], the SYNC-driven cycle, the watchdog and arming;
//! - [`watch`]: the watchdog's changes as events of the run's log;
//! - [`emulator`]: emulated CiA 402 drives, IMU and wheel encoder on the emulated bus,
//!   with the physics behind them supplied through [`emulator::EmulatedPhysics`].

pub mod bus;
pub mod canopen;
pub mod cia402;
pub mod config;
pub mod emulator;
pub mod fault;
pub mod frame;
pub mod geometry;
pub mod plant;
#[cfg(feature = "emulator-sim")]
pub mod sim_physics;
pub mod transport;
pub mod watch;

pub use config::{BusConfig, ConfigError};
pub use emulator::{EmulatedPhysics, RobotEmulator};
pub use frame::{BusEvent, Frame, Received};
pub use geometry::SteeringGeometry;
pub use plant::{Arming, Diagnostics, DriverError, FaultError, RobotPlant, Trouble, TroubleChange};
pub use transport::{BusError, CanBus, FaultInjection};
