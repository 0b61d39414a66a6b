//! # The acrobatic wheelie turn (thesis chapter 6, reconstructed)
//!
//! Controllers for the plant of `draisine_sim::wheelie`: the wheelie balance (sagittal
//! and frontal, [`balance`], designed in [`lqr`]), the hold as an engine behaviour
//! ([`hold`]), the phases without the turn (lift, hold, set down, land, ride on:
//! [`phases`]), the turning swing of the two-axis balancer and its geometric phase
//! ([`turn`]) and the feasibility check of a `WheelieTurn` step ([`check`]).
//! `docs/wheelie.md` has the derivation and the status: the plant, the hold and the
//! sagittal sequence work; the closed-loop turn does not (the frontal balance's region
//! of attraction, 0.3° of roll, is too small for the swing).

pub mod balance;
pub mod check;
pub mod hold;
pub mod lqr;
pub mod phases;
pub mod turn;
