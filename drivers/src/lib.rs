//! # draisine-drivers
//!
//! The robot: a CAN transport (SocketCAN, an emulated bus, candump files), CANopen and
//! CiA 402 drives, IMU and encoders, and the robot `Plant`; a bus emulator for tests.
