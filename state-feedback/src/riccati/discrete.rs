//! The discrete algebraic Riccati equation: structure-preserving doubling, then
//! Hewer refinement.

use nalgebra::{Cholesky, DMatrix};

use super::*;

/// Solves the discrete algebraic Riccati equation
/// `X = A'XA - A'XB (R + B'XB)^-1 B'XA + Q` for its stabilizing solution, and returns X, the
/// discrete LQR gain `K = (R + B'XB)^-1 B'XA` (for `u[k] = -K x[k]`), the z-plane
/// eigenvalues of `A - B K` and the relative residual.
///
/// Method: the structure-preserving doubling algorithm SDA (Chu, Fan, Lin and Wang 2004;
/// Chu, Fan, Lin 2005), which needs neither A nor the symplectic matrix to be inverted, then up
/// to two Newton-Hewer steps (Hewer 1971) in correction form, each a Stein equation solved
/// in Kronecker form (skipped for n > 24).
///
/// # Errors
///
/// The same as [`care`], with the stability boundary being the unit circle:
/// [`DesignError::NotStabilizable`] / [`DesignError::NotDetectable`] for an unreachable /
/// unweighted mode with |z| >= 1, [`DesignError::BoundaryEigenvalue`] for a symplectic
/// eigenvalue on the unit circle, [`DesignError::UnstableClosedLoop`] if the result has
/// |z| >= 1.
pub fn dare(
    a: &DMatrix<f64>,
    b: &DMatrix<f64>,
    q: &DMatrix<f64>,
    r: &DMatrix<f64>,
) -> Result<RiccatiSolution, DesignError> {
    let p = Problem::new(a, b, q, r, true)?;
    // As for care: the solve decides, the boundary eigenvalue is the reason if it fails.
    let boundary = unit_circle_eigenvalue(&p)?;
    dare_solve(&p).or_else(|e| from_a_neighbour(&p).map_err(|_| p.unsolved(boundary.unwrap_or(e))))
}

pub(super) fn dare_solve(p: &Problem) -> Result<RiccatiSolution, DesignError> {
    refine(p, doubling(p)?)
}

/// `Res(X) = A'XA - A'XB (R + B'XB)^-1 B'XA + Q - X`, its relative size and K(X).
pub(super) fn dare_residual(
    p: &Problem,
    x: &DMatrix<f64>,
) -> Result<(DMatrix<f64>, f64, DMatrix<f64>), DesignError> {
    let btx = p.b.transpose() * x;
    let s = &p.r + &btx * &p.b;
    let btxa = &btx * &p.a;
    let k = Cholesky::new(symmetrized(&s))
        .ok_or(DesignError::Singular { what: "R + B'XB" })?
        .solve(&btxa);
    let atxa = p.a.transpose() * x * &p.a;
    let correction = btxa.transpose() * &k;
    let res = &atxa - &correction + &p.q - x;
    let denom = p.q.norm() + x.norm() + atxa.norm() + correction.norm();
    let rel = relative(&res, denom);
    Ok((res, rel, k))
}

/// The doubling iteration: with `W = I + G_k H_k`,
/// `A_{k+1} = A_k W^-1 A_k`, `G_{k+1} = G_k + A_k W^-1 G_k A_k'`,
/// `H_{k+1} = H_k + A_k' H_k W^-1 A_k`, from `(A, G, Q)`; H_k converges quadratically to X.
pub(super) fn doubling(p: &Problem) -> Result<DMatrix<f64>, DesignError> {
    let n = p.n;
    let id = DMatrix::<f64>::identity(n, n);
    let tol = 10.0 * n as f64 * EPS;
    let (mut ak, mut gk, mut hk) = (p.a.clone(), p.g.clone(), p.q.clone());
    let mut previous = f64::INFINITY;
    for _ in 0..MAX_ITER {
        let lu = (&id + &gk * &hk).lu();
        let singular = DesignError::Singular {
            what: "I + G H in the doubling iteration",
        };
        let w_a = lu.solve(&ak).ok_or(singular.clone())?;
        let w_g = lu.solve(&gk).ok_or(singular)?;
        let a_next = &ak * &w_a;
        let g_next = symmetrized(&(&gk + &ak * w_g * ak.transpose()));
        let h_next = symmetrized(&(&hk + ak.transpose() * &hk * &w_a));
        if a_next
            .iter()
            .chain(g_next.iter())
            .chain(h_next.iter())
            .any(|v| !v.is_finite())
        {
            return Err(DesignError::Overflow {
                what: "the doubling iteration",
            });
        }
        let scale = h_next.norm();
        let change = if scale == 0.0 {
            0.0
        } else {
            (&h_next - &hk).norm() / scale
        };
        (ak, gk, hk) = (a_next, g_next, h_next);
        if change <= tol || (change < 1e-8 && change >= previous) {
            return Ok(hk);
        }
        previous = change;
    }
    Err(DesignError::NotConverged {
        what: "Riccati (doubling)",
        iterations: MAX_ITER,
    })
}

/// If A is invertible, the first eigenvalue of the symplectic matrix `M^-1 L`,
/// `L = [[A, 0], [-Q, I]]`, `M = [[I, G], [0, A']]`, on the unit circle (the pencil
/// `L - z M` has the closed-loop eigenvalues and their reciprocals) within rounding of the
/// unit circle, as the error to report if the solve fails. With A singular there is none;
/// the mode checks and the doubling iteration's convergence cover it.
pub(super) fn unit_circle_eigenvalue(p: &Problem) -> Result<Option<DesignError>, DesignError> {
    let n = p.n;
    let id = DMatrix::<f64>::identity(n, n);
    let mut l = DMatrix::zeros(2 * n, 2 * n);
    l.view_mut((0, 0), (n, n)).copy_from(&p.a);
    l.view_mut((n, 0), (n, n)).copy_from(&(-&p.q));
    l.view_mut((n, n), (n, n)).copy_from(&id);
    let mut m = DMatrix::<f64>::zeros(2 * n, 2 * n);
    m.view_mut((0, 0), (n, n)).copy_from(&id);
    m.view_mut((0, n), (n, n)).copy_from(&p.g);
    m.view_mut((n, n), (n, n)).copy_from(&p.a.transpose());
    let Some(s) = m.lu().solve(&l) else {
        return Ok(None);
    };
    if s.iter().any(|v| !v.is_finite()) {
        return Ok(None);
    }
    let tol = 100.0 * (2 * n) as f64 * EPS * s.norm().max(1.0);
    if !tol.is_finite() {
        return Ok(None);
    }
    Ok(eigenvalues(&s)?
        .into_iter()
        .find(|e| (e.norm() - 1.0).abs() <= tol)
        .map(|eigenvalue| DesignError::BoundaryEigenvalue {
            eigenvalue,
            rounding: tol,
            discrete: true,
        }))
}
