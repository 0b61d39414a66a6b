//! Linearisation of the wheelie plant and the discrete-time LQR gains of its balance
//! controllers. Design-time code: runs when a behaviour is built, never in a tick.

use draisine_sim::wheelie::model::{NQ, NU, q, u};
use draisine_sim::wheelie::{Contact, Inputs, WheelieModel};
use nalgebra::{SMatrix, SVector};

/// Dimension of the balance state
/// `z = (alpha, psi, beta, beta2, theta', alpha', psi', phi', beta', beta2', theta)`
/// (the position is left free: the balance does not care where; the heading `theta` is
/// last, so that the turn can hold and steer it, and a zero weight leaves it free).
pub const NZ: usize = 11;

/// Index of the heading `theta` in the balance state.
pub const Z_THETA: usize = 10;
/// Number of inputs `w = (F_r, tau_b, tau_b2)`.
pub const NW: usize = 3;

/// The balance state's positions in `q`.
pub const Z_Q: [usize; 4] = [q::ALPHA, q::PSI, q::BETA, q::BETA2];

/// The balance state of a configuration and speeds.
pub fn state_of(qv: &[f64; NQ], uv: &[f64; NU]) -> SVector<f64, NZ> {
    let mut z = SVector::<f64, NZ>::zeros();
    for (i, &k) in Z_Q.iter().enumerate() {
        z[i] = qv[k];
    }
    for k in 0..NU {
        z[4 + k] = uv[k];
    }
    z[Z_THETA] = qv[q::THETA];
    z
}

fn inputs_of(w: &SVector<f64, NW>) -> Inputs {
    Inputs {
        f_r: w[0],
        tau_b: w[1],
        tau_b2: w[2],
    }
}

/// `dz/dt` of the plant at `z` with inputs `w`, other coordinates from `q0`.
fn z_dot(
    model: &WheelieModel,
    contact: Contact,
    q0: &[f64; NQ],
    z: &SVector<f64, NZ>,
    w: &SVector<f64, NW>,
) -> SVector<f64, NZ> {
    let mut qv = *q0;
    for (i, &k) in Z_Q.iter().enumerate() {
        qv[k] = z[i];
    }
    qv[q::THETA] = z[Z_THETA];
    let mut uv = [0.0; NU];
    for k in 0..NU {
        uv[k] = z[4 + k];
    }
    match model.accelerations(contact, &qv, &uv, &inputs_of(w)) {
        Some(acc) => z_rate(&uv, &acc.u_dot),
        None => SVector::<f64, NZ>::from_element(f64::NAN),
    }
}

/// `dz/dt` from the speeds and accelerations.
fn z_rate(uv: &[f64; NU], u_dot: &[f64; NU]) -> SVector<f64, NZ> {
    let mut d = SVector::<f64, NZ>::zeros();
    d[0] = uv[u::ALPHA];
    d[1] = uv[u::PSI];
    d[2] = uv[u::BETA];
    d[3] = uv[u::BETA2];
    for k in 0..NU {
        d[4 + k] = u_dot[k];
    }
    d[Z_THETA] = uv[u::THETA];
    d
}

/// The accelerations with the front wheel up and the rear tyre stuck in yaw
/// (`theta' = 0` held, as the tyre's stick phase holds it): the free rows
/// `(alpha, psi, phi, beta, beta2)` of `M u' = f + B w` solved with `theta'' = 0`.
/// `None` when the mass matrix is singular.
pub fn yaw_held_accelerations(
    model: &WheelieModel,
    qv: &[f64; NQ],
    uv: &[f64; NU],
    w: &Inputs,
) -> Option<[f64; NU]> {
    const FREE: [usize; 5] = [u::ALPHA, u::PSI, u::PHI, u::BETA, u::BETA2];
    let m = model.mass_matrix(qv);
    let rhs = model.forcing(qv, uv) + model.input_forces(qv, uv, w);
    let mf = SMatrix::<f64, 5, 5>::from_fn(|i, j| m[(FREE[i], FREE[j])]);
    let rf = SVector::<f64, 5>::from_fn(|i, _| rhs[FREE[i]]);
    let af = mf.lu().solve(&rf)?;
    let mut u_dot = [0.0; NU];
    for (i, &k) in FREE.iter().enumerate() {
        u_dot[k] = af[i];
    }
    Some(u_dot)
}

/// The linearisation `(A, B)` of the wheelie with the rear tyre stuck in yaw
/// ([`yaw_held_accelerations`]): the design model of the turn's law, which runs while
/// the tyre sticks most of the time and never feeds the heading back. The heading and
/// yaw rate columns are zero (held, not states: with no weight they get no gain).
pub fn linearise_yaw_held(
    model: &WheelieModel,
    q0: &[f64; NQ],
    w0: &Inputs,
) -> (SMatrix<f64, NZ, NZ>, SMatrix<f64, NZ, NW>) {
    let f = |z: &SVector<f64, NZ>, w: &SVector<f64, NW>| -> SVector<f64, NZ> {
        let mut qv = *q0;
        for (i, &k) in Z_Q.iter().enumerate() {
            qv[k] = z[i];
        }
        let mut uv = [0.0; NU];
        for k in 0..NU {
            uv[k] = z[4 + k];
        }
        uv[u::THETA] = 0.0;
        match yaw_held_accelerations(model, &qv, &uv, &inputs_of(w)) {
            Some(acc) => z_rate(&uv, &acc),
            None => SVector::<f64, NZ>::from_element(f64::NAN),
        }
    };
    let (mut a, b) = jacobians(f, &state_of(q0, &[0.0; NU]), w0);
    for j in [4 + u::THETA, Z_THETA] {
        a.set_column(j, &SVector::<f64, NZ>::zeros());
    }
    (a, b)
}

/// Central-difference Jacobians of `f(z, w)` at `(z0, w0)`.
fn jacobians(
    f: impl Fn(&SVector<f64, NZ>, &SVector<f64, NW>) -> SVector<f64, NZ>,
    z0: &SVector<f64, NZ>,
    w0: &Inputs,
) -> (SMatrix<f64, NZ, NZ>, SMatrix<f64, NZ, NW>) {
    let w0 = SVector::<f64, NW>::new(w0.f_r, w0.tau_b, w0.tau_b2);
    let mut a = SMatrix::<f64, NZ, NZ>::zeros();
    let mut b = SMatrix::<f64, NZ, NW>::zeros();
    for j in 0..NZ {
        let (mut zp, mut zm) = (*z0, *z0);
        zp[j] += 1e-6;
        zm[j] -= 1e-6;
        a.set_column(j, &((f(&zp, &w0) - f(&zm, &w0)) / 2e-6));
    }
    for j in 0..NW {
        let (mut wp, mut wm) = (w0, w0);
        wp[j] += 1e-3;
        wm[j] -= 1e-3;
        b.set_column(j, &((f(z0, &wp) - f(z0, &wm)) / 2e-3));
    }
    (a, b)
}

/// Continuous-time linearisation `(A, B)` at `(q0, u = 0, w0)` by central differences.
pub fn linearise(
    model: &WheelieModel,
    contact: Contact,
    q0: &[f64; NQ],
    w0: &Inputs,
) -> (SMatrix<f64, NZ, NZ>, SMatrix<f64, NZ, NW>) {
    linearise_at(model, contact, q0, &[0.0; NU], w0)
}

/// Continuous-time linearisation `(A, B)` at `(q0, u0, w0)` by central differences: at
/// `u0` rolling straight (only `phi'` non-zero) it is the steady rolling wheelie, an
/// equilibrium too, whose linearisation has the rear wheel's gyroscopic roll–yaw coupling
/// (`I_w phi'`: 3 N·m·s at 6.5 m/s, more than the balancer wheel's 2.8 N·m·s).
pub fn linearise_at(
    model: &WheelieModel,
    contact: Contact,
    q0: &[f64; NQ],
    u0: &[f64; NU],
    w0: &Inputs,
) -> (SMatrix<f64, NZ, NZ>, SMatrix<f64, NZ, NW>) {
    let z0 = state_of(q0, u0);
    let w0 = SVector::<f64, NW>::new(w0.f_r, w0.tau_b, w0.tau_b2);
    let mut a = SMatrix::<f64, NZ, NZ>::zeros();
    let mut b = SMatrix::<f64, NZ, NW>::zeros();
    let h = 1e-6;
    for j in 0..NZ {
        let mut zp = z0;
        let mut zm = z0;
        zp[j] += h;
        zm[j] -= h;
        let col =
            (z_dot(model, contact, q0, &zp, &w0) - z_dot(model, contact, q0, &zm, &w0)) / (2.0 * h);
        a.set_column(j, &col);
    }
    if contact == Contact::BothWheels {
        // Pitch, its rate, the yaw rate and the heading are held by the ground: they are
        // not states there (left in, they would be uncontrollable modes with a cost).
        for j in [1, 4, 6, Z_THETA] {
            a.set_column(j, &SVector::<f64, NZ>::zeros());
        }
    }
    for j in 0..NW {
        let mut wp = w0;
        let mut wm = w0;
        let hw = 1e-3;
        wp[j] += hw;
        wm[j] -= hw;
        let col = (z_dot(model, contact, q0, &z0, &wp) - z_dot(model, contact, q0, &z0, &wm))
            / (2.0 * hw);
        b.set_column(j, &col);
    }
    (a, b)
}

/// Zero-order-hold discretisation by a fourth-order series, step `h`.
pub fn discretise(
    a: &SMatrix<f64, NZ, NZ>,
    b: &SMatrix<f64, NZ, NW>,
    h: f64,
) -> (SMatrix<f64, NZ, NZ>, SMatrix<f64, NZ, NW>) {
    let i = SMatrix::<f64, NZ, NZ>::identity();
    let ah = a * h;
    let ah2 = ah * ah;
    let ah3 = ah2 * ah;
    let ad = i + ah + ah2 / 2.0 + ah3 / 6.0 + ah3 * ah / 24.0;
    let bd = (i + ah / 2.0 + ah2 / 6.0 + ah3 / 24.0) * b * h;
    (ad, bd)
}

/// Why a gain design failed.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum DesignError {
    /// The Riccati iteration did not converge (an unstabilisable mode with weight).
    #[error("the Riccati iteration did not converge")]
    NoConvergence,
    /// A matrix to invert was singular.
    #[error("singular matrix in the gain design")]
    Singular,
}

/// Discrete-time LQR gain `K` (`w = -K z`) from the stabilising solution of the
/// discrete algebraic Riccati equation, by the structure-preserving doubling algorithm
/// (Chu, Fan & Lin 2005: quadratic convergence, a few tens of 10×10 inversions).
pub fn dlqr(
    ad: &SMatrix<f64, NZ, NZ>,
    bd: &SMatrix<f64, NZ, NW>,
    q_diag: &[f64; NZ],
    r_diag: &[f64; NW],
) -> Result<SMatrix<f64, NW, NZ>, DesignError> {
    let qm = SMatrix::<f64, NZ, NZ>::from_diagonal(&SVector::from_row_slice(q_diag));
    let rm = SMatrix::<f64, NW, NW>::from_diagonal(&SVector::from_row_slice(r_diag));
    let rinv = rm.try_inverse().ok_or(DesignError::Singular)?;
    let i = SMatrix::<f64, NZ, NZ>::identity();
    let mut a = *ad;
    let mut g = bd * rinv * bd.transpose();
    let mut h = qm;
    for _ in 0..200 {
        let w = (i + g * h).try_inverse().ok_or(DesignError::Singular)?;
        let a_next = a * w * a;
        let g_next = g + a * w * g * a.transpose();
        let h_next = h + a.transpose() * h * w * a;
        let change = (h_next - h).norm() / h_next.norm().max(1e-300);
        a = a_next;
        g = (g_next + g_next.transpose()) * 0.5;
        h = (h_next + h_next.transpose()) * 0.5;
        if change < 1e-13 {
            let s = (rm + bd.transpose() * h * bd)
                .try_inverse()
                .ok_or(DesignError::Singular)?;
            return Ok(s * bd.transpose() * h * ad);
        }
    }
    Err(DesignError::NoConvergence)
}

/// Largest modulus of the closed-loop discrete eigenvalues `eig(Ad - Bd K)`.
pub fn spectral_radius(
    ad: &SMatrix<f64, NZ, NZ>,
    bd: &SMatrix<f64, NZ, NW>,
    k: &SMatrix<f64, NW, NZ>,
) -> f64 {
    let cl = ad - bd * k;
    cl.complex_eigenvalues()
        .iter()
        .fold(0.0f64, |m, e| m.max(e.norm()))
}
