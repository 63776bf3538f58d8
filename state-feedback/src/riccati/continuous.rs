//! The continuous algebraic Riccati equation: the Hamiltonian sign function, then
//! Newton-Kleinman refinement.

use nalgebra::DMatrix;

use super::*;

/// Solves the continuous algebraic Riccati equation
/// `A'X + XA - X B R^-1 B' X + Q = 0` for its stabilizing solution, and returns X, the LQR
/// gain `K = R^-1 B' X` (for `u = -K x`), the eigenvalues of `A - B K` and the relative
/// residual.
///
/// Method: Newton iteration for the sign of the Hamiltonian matrix with determinant scaling
/// (Byers 1987), X from the least-squares solution of `(sign(H) + I) [I; X] = 0`, then up to
/// two Newton-Kleinman steps (Kleinman 1968) in correction form. The Newton steps solve their
/// Lyapunov equation in Kronecker form and are skipped for n > 24.
///
/// # Errors
///
/// - shape and value errors ([`DesignError::Empty`], [`DesignError::NotSquare`],
///   [`DesignError::ShapeMismatch`], [`DesignError::NonFinite`]): A finite n x n, B n x m,
///   Q n x n, R m x m;
/// - [`DesignError::RNotSymmetric`], [`DesignError::RNotPositive`],
///   [`DesignError::RNotPositiveDefinite`]: R must be symmetric positive definite;
/// - [`DesignError::QNotSymmetric`], [`DesignError::QNotPositiveSemidefinite`]: Q must be
///   symmetric positive semi-definite;
/// - [`DesignError::NotStabilizable`]: a mode with Re >= 0 is not reachable from the input;
/// - [`DesignError::NotDetectable`]: a mode with Re >= 0 is not weighted by Q;
/// - [`DesignError::BoundaryEigenvalue`], [`DesignError::SubspaceNotGraph`],
///   [`DesignError::UnstableClosedLoop`], [`DesignError::SolutionNotPositiveSemidefinite`]:
///   no stabilizing solution exists (numerically);
/// - [`DesignError::NotConverged`], [`DesignError::Singular`], [`DesignError::Inaccurate`],
///   [`DesignError::DecompositionFailed`], [`DesignError::Overflow`]: the iteration failed.
///
/// # Examples
///
/// ```
/// use nalgebra::DMatrix;
/// use state_feedback::care;
///
/// // Integrator x' = u with cost q x^2 + r u^2: X = sqrt(q r), K = sqrt(q / r).
/// let one = |v: f64| DMatrix::from_element(1, 1, v);
/// let sol = care(&one(0.0), &one(1.0), &one(4.0), &one(1.0))?;
/// assert!((sol.x[(0, 0)] - 2.0).abs() < 1e-14);
/// assert!((sol.k[(0, 0)] - 2.0).abs() < 1e-14);
/// assert!((sol.closed_loop_eigenvalues[0].re + 2.0).abs() < 1e-14);
/// # Ok::<(), state_feedback::DesignError>(())
/// ```
pub fn care(
    a: &DMatrix<f64>,
    b: &DMatrix<f64>,
    q: &DMatrix<f64>,
    r: &DMatrix<f64>,
) -> Result<RiccatiSolution, DesignError> {
    let p = Problem::new(a, b, q, r, false)?;
    let n = p.n;

    let h = hamiltonian(&p);

    // An eigenvalue within rounding of the imaginary axis means there may be no stabilizing
    // solution; the solve decides, and this is the reason given if it fails.
    let boundary_tol = 100.0 * (2 * n) as f64 * EPS * h.norm();
    let boundary = eigenvalues(&h)?
        .into_iter()
        .find(|e| boundary_tol.is_finite() && e.re.abs() <= boundary_tol)
        .map(|eigenvalue| DesignError::BoundaryEigenvalue {
            eigenvalue,
            rounding: boundary_tol,
            discrete: false,
        });
    care_solve(&p, &h)
        .or_else(|e| from_a_neighbour(&p).map_err(|_| p.unsolved(boundary.unwrap_or(e))))
}

/// `H = [[A, -G], [-Q, -A']]`.
pub(super) fn hamiltonian(p: &Problem) -> DMatrix<f64> {
    let n = p.n;
    let mut h = DMatrix::zeros(2 * n, 2 * n);
    h.view_mut((0, 0), (n, n)).copy_from(&p.a);
    h.view_mut((0, n), (n, n)).copy_from(&(-&p.g));
    h.view_mut((n, 0), (n, n)).copy_from(&(-&p.q));
    h.view_mut((n, n), (n, n)).copy_from(&(-p.a.transpose()));
    h
}

pub(super) fn care_solve(p: &Problem, h: &DMatrix<f64>) -> Result<RiccatiSolution, DesignError> {
    let s = matrix_sign(h)?;
    refine(p, graph_of_stable_subspace(&s, p.n)?)
}

/// Newton steps from a computed X of either equation (Kleinman in continuous time, Hewer
/// in discrete time, each in correction form: `F' D + D F = -Res(X)`, `D - F' D F = Res(X)`
/// with `F = A - B K(X)`), up to [`NEWTON_STEPS`] while they shrink the residual; then the
/// optimality check, and the checked solution.
pub(super) fn refine(p: &Problem, mut x: DMatrix<f64>) -> Result<RiccatiSolution, DesignError> {
    let (mut res, mut rel, mut k) = residual(p, &x)?;
    if p.n <= KRONECKER_MAX_N {
        for _ in 0..NEWTON_STEPS {
            if rel <= EPS {
                break;
            }
            let Ok(d) = newton_correction(p, &k, &res) else {
                break;
            };
            let x_new = symmetrized(&(&x + d));
            let Ok((res_new, rel_new, k_new)) = residual(p, &x_new) else {
                break;
            };
            if rel_new.is_nan() || rel_new >= rel {
                break;
            }
            (x, res, rel, k) = (x_new, res_new, rel_new, k_new);
        }
        // Optimality: a Newton step (the gain of the cost of A - B K) leaves an optimal K
        // unchanged. Where it does not, the iteration stopped short (a mode barely moved by
        // a tiny weight converges slowly) and the Newton steps finish the job.
        let mut previous_change = f64::INFINITY;
        for _ in 0..=POLISH_STEPS {
            let d = newton_correction(p, &k, &res)?;
            let x_new = symmetrized(&(&x + d));
            let (res_new, rel_new, k_new) = residual(p, &x_new)?;
            let change = gain_change(&k, &k_new);
            // Converged, or down to the rounding noise of the step (no longer contracting).
            if change <= OPTIMAL_GAIN_CHANGE || change >= previous_change {
                break;
            }
            if !rel_new.is_finite() || change.is_nan() {
                return Err(DesignError::NotOptimal { change });
            }
            previous_change = change;
            (x, res, rel, k) = (x_new, res_new, rel_new, k_new);
        }
    }
    optimal(p, x, (res, rel, k))
}

/// The checked solution X (with its residual, relative residual and gain), refused if one
/// more Newton step would still change its gain ([`check_optimal`]).
///
/// A gain whose columns differ in size by more than [`SPREAD_GAIN`] is accurate only
/// normwise: its small entries may be wrong in every digit. Newton's method in gain form, in
/// coordinates that make the columns alike, finishes it (from a stabilizing gain it converges
/// to the optimum), and its last step is the check.
pub(super) fn optimal(
    p: &Problem,
    x: DMatrix<f64>,
    (res, rel, k): (DMatrix<f64>, f64, DMatrix<f64>),
) -> Result<RiccatiSolution, DesignError> {
    if p.n <= KRONECKER_MAX_N && column_scaling(&k).is_some() {
        p.stabilizing(&closed_loop_spectrum(&p.a, &p.b, &k)?.poles)?;
        let (x, k) = newton_in_gain_form(p, k)?;
        let rel = residual(p, &x)?.1;
        return p.finish(x, k, rel);
    }
    if p.n <= KRONECKER_MAX_N {
        let d = newton_correction(p, &k, &res)?;
        check_optimal(&k, &residual(p, &symmetrized(&(&x + d)))?.2)?;
    }
    p.finish(x, k, rel)
}

/// `log10 ||M||_F`, without the overflow or underflow of the squares in `||M||_F` itself
/// (-inf for a zero matrix).
pub(super) fn log10_norm(m: &DMatrix<f64>) -> f64 {
    let largest = m.amax();
    if largest == 0.0 {
        return f64::NEG_INFINITY;
    }
    largest.log10() + (m / largest).norm().log10()
}

/// The power of 2 nearest to `x` (1 for 0 or a non-finite x).
pub(super) fn power_of_two_near(x: f64) -> f64 {
    if !(x.is_finite() && x > 0.0) {
        return 1.0;
    }
    // The cast is of a number in -1075..=1024.
    2f64.powi((x.log2().round() as i32).clamp(-1000, 1000))
}

/// `||K_new - K|| / max(||K||, ||K_new||)` (0 for two zero gains).
pub(super) fn gain_change(k: &DMatrix<f64>, k_new: &DMatrix<f64>) -> f64 {
    let size = k.norm().max(k_new.norm());
    if size == 0.0 {
        0.0
    } else {
        (k_new - k).norm() / size
    }
}

/// Refuses a gain that one more Newton step would still change by more than
/// [`REFUSED_GAIN_CHANGE`].
pub(super) fn check_optimal(k: &DMatrix<f64>, k_next: &DMatrix<f64>) -> Result<(), DesignError> {
    let change = gain_change(k, k_next);
    if change.is_nan() || change > REFUSED_GAIN_CHANGE {
        return Err(DesignError::NotOptimal { change });
    }
    Ok(())
}

/// `Res(X) = A'X + XA - XGX + Q`, its relative size and `K(X) = R^-1 B' X`.
///
/// XGX is formed as `(XB) K`: X B is where the cancellation happens when X is large and
/// nearly singular along B, and forming it once (rather than `(X G) X`) keeps the residual
/// evaluation at the rounding level of the terms.
pub(super) fn care_residual(p: &Problem, x: &DMatrix<f64>) -> (DMatrix<f64>, f64, DMatrix<f64>) {
    let xb = x * &p.b;
    let k = p.chol_r.solve(&xb.transpose());
    let xgx = symmetrized(&(&xb * &k));
    let atx = p.a.transpose() * x;
    let res = &atx + atx.transpose() - &xgx + &p.q;
    let denom = p.q.norm() + 2.0 * atx.norm() + xgx.norm();
    let rel = relative(&res, denom);
    (res, rel, k)
}

/// Sign of a matrix without eigenvalues on the imaginary axis, by the Newton iteration
/// `Z <- (mu Z + (mu Z)^-1) / 2` with Byers' determinant scaling `mu = |det Z|^(-1/N)` while
/// far from convergence.
pub(super) fn matrix_sign(h: &DMatrix<f64>) -> Result<DMatrix<f64>, DesignError> {
    let dim = h.nrows();
    let tol = 10.0 * dim as f64 * EPS;
    let mut z = h.clone();
    let mut scaling = true;
    let mut previous = f64::INFINITY;
    for _ in 0..MAX_ITER {
        let lu = z.clone().lu();
        // A singular iterate means an eigenvalue reached the imaginary axis.
        let z_inv = lu.try_inverse().ok_or(DesignError::Singular {
            what: "a sign-function iterate of the Hamiltonian (no stabilizing solution)",
        })?;
        let mu = if scaling {
            // |det Z|^(-1/N) from the log of the LU pivots: det itself can over/underflow.
            let u = lu.u();
            let log_det: f64 = (0..dim).map(|i| u[(i, i)].abs().ln()).sum();
            let mu = (-log_det / dim as f64).exp();
            if mu.is_finite() && mu > 0.0 { mu } else { 1.0 }
        } else {
            1.0
        };
        let z_new = (&z * mu + z_inv * (1.0 / mu)) * 0.5;
        if z_new.iter().any(|v| !v.is_finite()) {
            return Err(DesignError::Overflow {
                what: "the matrix sign iteration",
            });
        }
        let change = (&z_new - &z).norm() / z_new.norm();
        z = z_new;
        if change <= tol {
            return Ok(z);
        }
        if change < 1e-2 {
            // Close to the limit: unscaled steps converge quadratically.
            scaling = false;
        }
        // Stagnation at the rounding level: the Newton refinement takes it from here.
        if !scaling && change < 1e-8 && change >= previous {
            return Ok(z);
        }
        previous = change;
    }
    Err(DesignError::NotConverged {
        what: "Riccati (matrix sign function)",
        iterations: MAX_ITER,
    })
}

/// X from the stable invariant subspace: with S = sign(H), the columns of [I; X] span
/// ker(S + I), so `[S12; S22 + I] X = -[S11 + I; S21]`, solved by least squares (QR).
pub(super) fn graph_of_stable_subspace(
    s: &DMatrix<f64>,
    n: usize,
) -> Result<DMatrix<f64>, DesignError> {
    let id = DMatrix::<f64>::identity(n, n);
    let mut lhs = DMatrix::zeros(2 * n, n);
    lhs.view_mut((0, 0), (n, n))
        .copy_from(&s.view((0, n), (n, n)));
    lhs.view_mut((n, 0), (n, n))
        .copy_from(&(s.view((n, n), (n, n)) + &id));
    let mut rhs = DMatrix::zeros(2 * n, n);
    rhs.view_mut((0, 0), (n, n))
        .copy_from(&(-(s.view((0, 0), (n, n)) + &id)));
    rhs.view_mut((n, 0), (n, n))
        .copy_from(&(-s.view((n, 0), (n, n))));

    let qr = lhs.qr();
    let rm = qr.r();
    // A (numerically) rank-deficient [S12; S22 + I] means the subspace is not a graph.
    let diag_max = rm.diagonal().amax();
    if rm
        .diagonal()
        .iter()
        .any(|d| d.abs() <= 100.0 * n as f64 * EPS * diag_max)
    {
        return Err(DesignError::SubspaceNotGraph);
    }
    let x = rm
        .solve_upper_triangular(&(qr.q().transpose() * rhs))
        .ok_or(DesignError::SubspaceNotGraph)?;
    Ok(symmetrized(&x))
}
