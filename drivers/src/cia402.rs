//! CiA 402 drives (IEC 61800-7-201 / CiA 402-2, "CANopen device profile for drives and
//! motion control"): the power drive system state machine, its statusword (0x6041) and
//! controlword (0x6040), seen from the computer and from an emulated drive.
//!
//! The state machine (CiA 402-2, "Finite state automaton", transitions 0–16):
//!
//! ```text
//! Not ready to switch on ─1─► Switch on disabled ─2─► Ready to switch on ─3─► Switched on ─4─► Operation enabled
//!                              ▲  ▲ ◄──────7────────────┘  ◄───6────────────┘  ◄───5─────┘   │ │
//!                              │  └──────────10 (from switched on), 9, 12 (disable voltage)──┘ │
//!                              │                                   Quick stop active ◄──11─────┘ (16 back)
//!                              └──15── Fault ◄─14── Fault reaction active ◄─13── (any state, on a fault)
//! ```

use draisine_engine::DriveState;

/// A state of the CiA 402 state machine.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum State402 {
    /// Low-level power on, the drive initialises (no communication of commands).
    NotReadyToSwitchOn,
    /// Initialised; high voltage may be off; no torque.
    SwitchOnDisabled,
    /// High voltage may be on; no torque.
    ReadyToSwitchOn,
    /// Power stage ready; no torque.
    SwitchedOn,
    /// Torque follows the targets.
    OperationEnabled,
    /// The quick-stop function runs (the drive brakes).
    QuickStopActive,
    /// A fault was detected; the fault reaction runs.
    FaultReactionActive,
    /// Fault; no torque until a fault reset.
    Fault,
}

/// Statusword bits (0x6041).
pub mod sw {
    /// Bit 0: ready to switch on.
    pub const READY_TO_SWITCH_ON: u16 = 1 << 0;
    /// Bit 1: switched on.
    pub const SWITCHED_ON: u16 = 1 << 1;
    /// Bit 2: operation enabled.
    pub const OPERATION_ENABLED: u16 = 1 << 2;
    /// Bit 3: fault.
    pub const FAULT: u16 = 1 << 3;
    /// Bit 4: voltage enabled.
    pub const VOLTAGE_ENABLED: u16 = 1 << 4;
    /// Bit 5: quick stop (active low: 0 while a quick stop runs).
    pub const QUICK_STOP: u16 = 1 << 5;
    /// Bit 6: switch on disabled.
    pub const SWITCH_ON_DISABLED: u16 = 1 << 6;
    /// Bit 7: warning.
    pub const WARNING: u16 = 1 << 7;
    /// Bit 9: remote (the controlword is obeyed).
    pub const REMOTE: u16 = 1 << 9;
    /// Bit 10: target reached.
    pub const TARGET_REACHED: u16 = 1 << 10;
    /// Bit 12 in profile position mode: set-point acknowledge.
    pub const SET_POINT_ACK: u16 = 1 << 12;
}

/// Controlword bits (0x6040).
pub mod cw {
    /// Bit 0: switch on.
    pub const SWITCH_ON: u16 = 1 << 0;
    /// Bit 1: enable voltage.
    pub const ENABLE_VOLTAGE: u16 = 1 << 1;
    /// Bit 2: quick stop (active low).
    pub const QUICK_STOP: u16 = 1 << 2;
    /// Bit 3: enable operation.
    pub const ENABLE_OPERATION: u16 = 1 << 3;
    /// Bit 4 in profile position mode: new set-point.
    pub const NEW_SET_POINT: u16 = 1 << 4;
    /// Bit 5 in profile position mode: change set immediately.
    pub const CHANGE_SET_IMMEDIATELY: u16 = 1 << 5;
    /// Bit 7: fault reset (on its rising edge).
    pub const FAULT_RESET: u16 = 1 << 7;
}

impl State402 {
    /// Decode a statusword (CiA 402-2 statusword state coding; `x` bits are ignored):
    ///
    /// | state | bits 6,5,3,2,1,0 | mask |
    /// |---|---|---|
    /// | not ready to switch on | 0 x 0 0 0 0 | 0x4F = 0x00 |
    /// | switch on disabled | 1 x 0 0 0 0 | 0x4F = 0x40 |
    /// | ready to switch on | 0 1 0 0 0 1 | 0x6F = 0x21 |
    /// | switched on | 0 1 0 0 1 1 | 0x6F = 0x23 |
    /// | operation enabled | 0 1 0 1 1 1 | 0x6F = 0x27 |
    /// | quick stop active | 0 0 0 1 1 1 | 0x6F = 0x07 |
    /// | fault reaction active | 0 x 1 1 1 1 | 0x4F = 0x0F |
    /// | fault | 0 x 1 0 0 0 | 0x4F = 0x08 |
    ///
    /// `None` for a combination the profile does not define.
    pub const fn from_statusword(sw: u16) -> Option<State402> {
        match sw & 0x4F {
            0x00 => return Some(State402::NotReadyToSwitchOn),
            0x40 => return Some(State402::SwitchOnDisabled),
            0x0F => return Some(State402::FaultReactionActive),
            0x08 => return Some(State402::Fault),
            _ => {}
        }
        match sw & 0x6F {
            0x21 => Some(State402::ReadyToSwitchOn),
            0x23 => Some(State402::SwitchedOn),
            0x27 => Some(State402::OperationEnabled),
            0x07 => Some(State402::QuickStopActive),
            _ => None,
        }
    }

    /// The state bits of the statusword a drive in this state reports (bit 4, voltage
    /// enabled, set where the power stage has voltage).
    pub const fn statusword_bits(self) -> u16 {
        match self {
            State402::NotReadyToSwitchOn => 0x0000,
            State402::SwitchOnDisabled => 0x0040,
            State402::ReadyToSwitchOn => 0x0031,
            State402::SwitchedOn => 0x0033,
            State402::OperationEnabled => 0x0037,
            State402::QuickStopActive => 0x0017,
            State402::FaultReactionActive => 0x001F,
            State402::Fault => 0x0018,
        }
    }

    /// The engine's view of this state.
    pub const fn drive_state(self) -> DriveState {
        match self {
            State402::OperationEnabled => DriveState::OperationEnabled,
            State402::QuickStopActive => DriveState::QuickStop,
            State402::FaultReactionActive | State402::Fault => DriveState::Fault,
            _ => DriveState::Disabled,
        }
    }

    /// True when the drive produces the commanded torque or position.
    pub const fn follows_targets(self) -> bool {
        matches!(self, State402::OperationEnabled)
    }
}

/// Controlword commands (CiA 402-2 controlword command coding, bits 7, 3, 2, 1, 0).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Command402 {
    /// `0 x 1 1 0`: transitions 2, 6, 8 (to ready to switch on).
    Shutdown,
    /// `0 0 1 1 1`: transition 3 (to switched on); also "disable operation", 5.
    SwitchOn,
    /// `0 1 1 1 1`: transitions 4 and 16 (to operation enabled), 3+4 from ready.
    EnableOperation,
    /// `0 x x 0 x`: transitions 7, 9, 10, 12 (to switch on disabled).
    DisableVoltage,
    /// `0 x 0 1 x`: transitions 7, 10, 11 (quick stop).
    QuickStop,
    /// `0→1` on bit 7: transition 15 (fault → switch on disabled).
    FaultReset,
}

impl Command402 {
    /// The controlword of the command (lowest bits; mode-specific bits clear). For
    /// [`Command402::FaultReset`], the word with bit 7 set; the edge needs a word without
    /// it first.
    pub const fn controlword(self) -> u16 {
        match self {
            Command402::Shutdown => 0x0006,
            Command402::SwitchOn => 0x0007,
            Command402::EnableOperation => 0x000F,
            Command402::DisableVoltage => 0x0000,
            Command402::QuickStop => 0x0002,
            Command402::FaultReset => 0x0080,
        }
    }

    /// Decode a controlword as a drive does: the fault-reset edge first (given the
    /// previous word), then disable voltage, quick stop, shutdown, switch on, enable.
    /// `None` for bit patterns the profile leaves undefined.
    pub const fn from_controlword(word: u16, previous: u16) -> Option<Command402> {
        if word & cw::FAULT_RESET != 0 && previous & cw::FAULT_RESET == 0 {
            return Some(Command402::FaultReset);
        }
        if word & cw::ENABLE_VOLTAGE == 0 {
            return Some(Command402::DisableVoltage);
        }
        if word & cw::QUICK_STOP == 0 {
            return Some(Command402::QuickStop);
        }
        match word & 0x0F {
            0x06 | 0x0E => Some(Command402::Shutdown),
            0x07 => Some(Command402::SwitchOn),
            0x0F => Some(Command402::EnableOperation),
            _ => None,
        }
    }
}

/// What the computer wants of a drive.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Goal {
    /// No torque: the drive waits in "switch on disabled" (disarmed, never enabled).
    Off,
    /// Power stage ready but no torque: "ready to switch on" (disarmed after a run).
    Ready,
    /// Follow the targets: "operation enabled" (armed).
    Enabled,
    /// Brake with the drive's quick-stop function.
    QuickStop,
}

/// The controlword that moves a drive one transition towards `goal` from `state`.
/// A drive in fault stays there (controlword 0) until [`fault_reset_word`] is used: the
/// computer never resets a fault on its own.
pub const fn next_controlword(state: State402, goal: Goal) -> u16 {
    use Command402 as C;
    use State402 as S;
    let c = match (goal, state) {
        (_, S::NotReadyToSwitchOn | S::FaultReactionActive | S::Fault) => C::DisableVoltage,
        (Goal::Off, _) => C::DisableVoltage,
        (Goal::Ready, S::QuickStopActive) => C::DisableVoltage,
        (Goal::Ready, _) => C::Shutdown,
        (Goal::Enabled, S::SwitchOnDisabled) => C::Shutdown,
        (Goal::Enabled, S::ReadyToSwitchOn) => C::SwitchOn,
        (Goal::Enabled, S::SwitchedOn | S::OperationEnabled | S::QuickStopActive) => {
            C::EnableOperation
        }
        (Goal::QuickStop, S::OperationEnabled | S::QuickStopActive) => C::QuickStop,
        (Goal::QuickStop, _) => C::DisableVoltage,
    };
    c.controlword()
}

/// The controlword sequence of a fault reset: a word without bit 7, then one with it
/// (the drive acts on the rising edge, transition 15). `phase` counts cycles from 0.
pub const fn fault_reset_word(phase: u32) -> u16 {
    if phase.is_multiple_of(2) {
        Command402::DisableVoltage.controlword()
    } else {
        Command402::FaultReset.controlword()
    }
}

/// An emulated drive's state machine: the device side of the same automaton.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct DeviceStateMachine {
    state: State402,
    previous_word: u16,
}

impl Default for DeviceStateMachine {
    fn default() -> Self {
        DeviceStateMachine::new()
    }
}

impl DeviceStateMachine {
    /// A drive after power-on: transition 0 leads to "not ready to switch on", and
    /// transition 1 follows automatically once initialised.
    pub const fn new() -> DeviceStateMachine {
        DeviceStateMachine {
            state: State402::SwitchOnDisabled,
            previous_word: 0,
        }
    }

    /// The current state.
    pub const fn state(&self) -> State402 {
        self.state
    }

    /// A fault occurs (transitions 13 then 14: the emulated fault reaction is immediate).
    pub fn fault(&mut self) {
        self.state = State402::Fault;
    }

    /// Apply a controlword; returns the new state. Undefined patterns change nothing.
    pub fn apply(&mut self, word: u16) -> State402 {
        use Command402 as C;
        use State402 as S;
        let previous = self.previous_word;
        self.previous_word = word;
        let Some(cmd) = C::from_controlword(word, previous) else {
            return self.state;
        };
        self.state = match (self.state, cmd) {
            (S::Fault, C::FaultReset) => S::SwitchOnDisabled,
            (S::Fault | S::FaultReactionActive | S::NotReadyToSwitchOn, _) => self.state,
            (S::SwitchOnDisabled, C::Shutdown) => S::ReadyToSwitchOn,
            (S::ReadyToSwitchOn, C::SwitchOn) => S::SwitchedOn,
            (S::ReadyToSwitchOn, C::EnableOperation) => S::OperationEnabled,
            (S::SwitchedOn, C::EnableOperation) => S::OperationEnabled,
            (S::OperationEnabled, C::SwitchOn) => S::SwitchedOn,
            (S::SwitchedOn | S::OperationEnabled, C::Shutdown) => S::ReadyToSwitchOn,
            (S::ReadyToSwitchOn | S::SwitchedOn, C::DisableVoltage | C::QuickStop) => {
                S::SwitchOnDisabled
            }
            (S::OperationEnabled | S::QuickStopActive, C::DisableVoltage) => S::SwitchOnDisabled,
            (S::OperationEnabled, C::QuickStop) => S::QuickStopActive,
            (S::QuickStopActive, C::EnableOperation) => S::OperationEnabled,
            (s, _) => s,
        };
        self.state
    }
}

/// CiA 402 modes of operation (0x6060 / 0x6061 values).
pub mod mode {
    /// Profile position.
    pub const PROFILE_POSITION: i8 = 1;
    /// Cyclic synchronous position.
    pub const CYCLIC_SYNC_POSITION: i8 = 8;
    /// Cyclic synchronous velocity.
    pub const CYCLIC_SYNC_VELOCITY: i8 = 9;
    /// Cyclic synchronous torque.
    pub const CYCLIC_SYNC_TORQUE: i8 = 10;
}

/// The 0x6060 value of a robot-file drive mode.
pub const fn mode_value(m: crate::bus::DriveMode) -> i8 {
    use crate::bus::DriveMode as M;
    match m {
        M::CyclicSynchronousTorque => mode::CYCLIC_SYNC_TORQUE,
        M::CyclicSynchronousPosition => mode::CYCLIC_SYNC_POSITION,
        M::ProfilePosition => mode::PROFILE_POSITION,
    }
}
