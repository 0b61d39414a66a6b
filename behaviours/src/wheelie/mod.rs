//! # The acrobatic wheelie turn (thesis chapter 6, reconstructed)
//!
//! Controllers for the plant of `draisine_sim::wheelie`: the wheelie balance (sagittal
//! and frontal, [`balance`], designed in [`lqr`]), the hold as an engine behaviour
//! ([`hold`]), the turning swing of the two-axis balancer and its geometric phase
//! ([`turn`]) and the feasibility check of a `WheelieTurn` step ([`check`]).
//! `docs/wheelie.md` has the derivation and the status: the plant and the hold work; the
//! closed-loop turn does not yet (the frontal balance's region of attraction is too
//! small for the swing), so the lift-off/turn/set-down/land phases are not built.

pub mod balance;
pub mod check;
pub mod hold;
pub mod lqr;
pub mod turn;
