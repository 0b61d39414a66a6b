//! The steering geometry the robot plant and the emulated drives share (here so that the
//! emulator does not import the plant).

/// Geometry the drivers need to turn steering-shaft quantities into the thesis' `phi`
/// and `tau_sigma` (from the robot file's model parameters, Table 2.1).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SteeringGeometry {
    /// Wheelbase `b`, m.
    pub wheelbase_m: f64,
    /// Head angle `eta`, rad.
    pub head_angle_rad: f64,
    /// Balancer shift reported when there is no linear motor (the nominal `h_b`), m.
    pub nominal_shift_m: f64,
}

impl SteeringGeometry {
    /// Front wheel direction `phi` from the steering shaft angle `psi` and roll `alpha`,
    /// by (2.3): `tan(phi) cos(alpha) = tan(psi) sin(eta)`.
    pub fn phi(&self, psi: f64, alpha: f64) -> f64 {
        (psi.tan() * self.head_angle_rad.sin() / alpha.cos()).atan()
    }

    /// `phi_dot` from `psi_dot`, differentiating (2.3) at constant roll:
    /// `phi_dot = psi_dot sin(eta) sec²(psi) / (cos(alpha) sec²(phi))`.
    pub fn phi_dot(&self, psi: f64, psi_dot: f64, alpha: f64) -> f64 {
        let phi = self.phi(psi, alpha);
        psi_dot * self.head_angle_rad.sin() * phi.cos().powi(2) / (alpha.cos() * psi.cos().powi(2))
    }

    /// `d sigma / d psi`, with `sigma = tan(phi)/b` and (2.3):
    /// `sin(eta) / (b cos(alpha) cos²(psi))`. By virtual work `tau_psi = tau_sigma dsigma/dpsi`.
    pub fn dsigma_dpsi(&self, psi: f64, alpha: f64) -> f64 {
        self.head_angle_rad.sin() / (self.wheelbase_m * alpha.cos() * psi.cos().powi(2))
    }
}
