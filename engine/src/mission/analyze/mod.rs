//! Stage 3, **analyze**: the checks, one file per concern.

pub(crate) mod graph;
pub(crate) mod guards;
pub(crate) mod paths;
pub(crate) mod scenario;
pub(crate) mod transitions;
pub(crate) mod units;
