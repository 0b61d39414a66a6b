//! Continuous-time LQR: the algebraic Riccati equation `Aᵀ P + P A − P B R⁻¹ Bᵀ P + Q = 0`
//! solved offline (at construction) by the matrix sign function of the Hamiltonian
//! (Roberts 1971; Byers' determinant scaling), then `K = R⁻¹ Bᵀ P`, `u = −K x`.
//!
//! Runs only when a controller is built, so it may allocate (`DMatrix`).

use nalgebra::DMatrix;

/// Why an LQR design failed.
#[derive(Debug, thiserror::Error, Clone, PartialEq)]
pub enum LqrError {
    /// Sizes of A, B, Q, R do not agree.
    #[error("LQR: matrix sizes do not agree ({0})")]
    Shape(&'static str),
    /// The Hamiltonian has eigenvalues on the imaginary axis (not stabilisable or not
    /// detectable with these weights) or R is singular.
    #[error("LQR: the Riccati equation has no stabilising solution ({0})")]
    NoSolution(&'static str),
}

/// Solve the continuous algebraic Riccati equation; returns `P` (symmetric, stabilising).
pub fn care(
    a: &DMatrix<f64>,
    b: &DMatrix<f64>,
    q: &DMatrix<f64>,
    r: &DMatrix<f64>,
) -> Result<DMatrix<f64>, LqrError> {
    let n = a.nrows();
    let m = b.ncols();
    if a.ncols() != n || b.nrows() != n || q.shape() != (n, n) || r.shape() != (m, m) {
        return Err(LqrError::Shape("A n×n, B n×m, Q n×n, R m×m"));
    }
    let r_inv = r
        .clone()
        .try_inverse()
        .ok_or(LqrError::NoSolution("R is singular"))?;
    let s = b * &r_inv * b.transpose();
    let mut z = DMatrix::<f64>::zeros(2 * n, 2 * n);
    z.view_mut((0, 0), (n, n)).copy_from(a);
    z.view_mut((0, n), (n, n)).copy_from(&(-&s));
    z.view_mut((n, 0), (n, n)).copy_from(&(-q));
    z.view_mut((n, n), (n, n)).copy_from(&(-a.transpose()));
    let dim = (2 * n) as f64;
    for _ in 0..100 {
        let z_inv = z.clone().try_inverse().ok_or(LqrError::NoSolution(
            "Hamiltonian eigenvalue on the imaginary axis",
        ))?;
        let det = z.determinant().abs();
        let c = if det.is_finite() && det > 0.0 {
            det.powf(1.0 / dim)
        } else {
            1.0
        };
        let next = (&z / c + &z_inv * c) * 0.5;
        let change = (&next - &z).norm() / next.norm().max(1e-300);
        z = next;
        if change < 1e-13 {
            break;
        }
    }
    // sign(H) = W; P solves [W12; W22 + I] P = -[W11 + I; W21] (least squares).
    let eye = DMatrix::<f64>::identity(n, n);
    let mut lhs = DMatrix::<f64>::zeros(2 * n, n);
    lhs.view_mut((0, 0), (n, n))
        .copy_from(&z.view((0, n), (n, n)));
    lhs.view_mut((n, 0), (n, n))
        .copy_from(&(z.view((n, n), (n, n)) + &eye));
    let mut rhs = DMatrix::<f64>::zeros(2 * n, n);
    rhs.view_mut((0, 0), (n, n))
        .copy_from(&(-(z.view((0, 0), (n, n)) + &eye)));
    rhs.view_mut((n, 0), (n, n))
        .copy_from(&(-z.view((n, 0), (n, n))));
    let normal = lhs.transpose() * &lhs;
    let p = normal
        .try_inverse()
        .ok_or(LqrError::NoSolution("sign function did not converge"))?
        * lhs.transpose()
        * rhs;
    let p = (&p + p.transpose()) * 0.5;
    if p.iter().any(|x| !x.is_finite()) {
        return Err(LqrError::NoSolution("non-finite solution"));
    }
    Ok(p)
}

/// The LQR gain `K = R⁻¹ Bᵀ P` (so `u = −K x`).
pub fn lqr(
    a: &DMatrix<f64>,
    b: &DMatrix<f64>,
    q: &DMatrix<f64>,
    r: &DMatrix<f64>,
) -> Result<DMatrix<f64>, LqrError> {
    let p = care(a, b, q, r)?;
    let r_inv = r
        .clone()
        .try_inverse()
        .ok_or(LqrError::NoSolution("R is singular"))?;
    Ok(r_inv * b.transpose() * p)
}

/// Largest real part of the eigenvalues of `A − B K` (negative when the loop is stable).
pub fn closed_loop_abscissa(a: &DMatrix<f64>, b: &DMatrix<f64>, k: &DMatrix<f64>) -> f64 {
    let acl = a - b * k;
    acl.complex_eigenvalues()
        .iter()
        .map(|e| e.re)
        .fold(f64::NEG_INFINITY, f64::max)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::{DesignModel, DesignParams};

    /// The Riccati residual vanishes and the loop is stable on (2.41).
    #[test]
    fn solves_riccati_for_2_41() {
        let (a4, b4) = DesignParams::thesis().case1().linear_upright();
        let a = DMatrix::from_fn(4, 4, |i, j| a4[i][j]);
        let b = DMatrix::from_fn(4, 1, |i, _| b4[i]);
        let q = DMatrix::from_diagonal(&nalgebra::DVector::from_vec(vec![100.0, 1.0, 1.0, 0.1]));
        let r = DMatrix::from_element(1, 1, 0.01);
        let p = care(&a, &b, &q, &r).expect("solvable");
        let res = a.transpose() * &p + &p * &a - &p * &b * (1.0 / 0.01) * b.transpose() * &p + &q;
        assert!(res.norm() < 1e-6 * p.norm(), "residual {}", res.norm());
        let k = lqr(&a, &b, &q, &r).expect("solvable");
        assert!(closed_loop_abscissa(&a, &b, &k) < 0.0);
    }

    /// Scalar case by hand: `a = 1, b = 1, q = 1, r = 1` gives `p = 1 + √2`.
    #[test]
    fn scalar_case() {
        let one = DMatrix::from_element(1, 1, 1.0);
        let p = care(&one, &one, &one, &one).expect("solvable");
        assert!((p[(0, 0)] - (1.0 + 2f64.sqrt())).abs() < 1e-10);
    }
}
