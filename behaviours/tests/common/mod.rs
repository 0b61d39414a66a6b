//! Shared set-up of the closed-loop tests: the thesis robot and its gain table.
#![allow(dead_code)]

use draisine_behaviours::gains::GainTable;
use draisine_behaviours::model::{BalancerGeometry, DesignParams};
use draisine_sim::robot::Robot;
use std::path::PathBuf;

/// `missions/robots/passol.ron`, the thesis robot.
pub fn robot() -> Robot {
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../missions/robots/passol.ron");
    match draisine_sim::robot::load_file(&path) {
        Ok(r) => r,
        Err(e) => panic!("{e}"),
    }
}

/// `missions/robots/passol-gains.ron`.
pub fn gains() -> GainTable {
    match GainTable::passol() {
        Ok(g) => g,
        Err(e) => panic!("{e}"),
    }
}

pub fn deg(x: f64) -> f64 {
    x.to_radians()
}

/// The thesis robot with its design parameters and balancer geometry.
pub fn design() -> (draisine_sim::robot::Robot, DesignParams, BalancerGeometry) {
    let r = robot();
    let p = DesignParams::from_robot(&r);
    let g = BalancerGeometry::from_robot(&r, &p);
    (r, p, g)
}
