//! Continuous and discrete algebraic Riccati equations and the LQR gains built on them.
//!
//! Both solvers have the same shape: validate, compute X with a structure-exploiting global
//! method, polish X with up to two Newton steps, and check that the result is what was asked
//! for (stabilizing, positive semi-definite, small residual).
//!
//! Why these methods: the Hamiltonian sign function (CARE) and the structure-preserving doubling
//! algorithm (DARE) need nothing beyond LU factorizations, which nalgebra has, whereas the
//! usual Schur method needs an ordered real Schur form, which nalgebra lacks. Both converge
//! quadratically, are accurate to roughly cond(problem) * eps, and fail loudly (a singular
//! iterate or no convergence) exactly when eigenvalues sit on the stability boundary. A Newton
//! step (Kleinman for CARE, Hewer for DARE) then removes the remaining error: from a
//! stabilizing start it is a contraction, and taking it in correction form (solve for the
//! update from the current residual) brings the relative residual to ~1e-15.

use nalgebra::{Cholesky, Complex, DMatrix, Dyn};

use crate::error::DesignError;
use crate::linalg::{
    EPS, KRONECKER_MAX_N, asymmetry, check_shape, check_system, eigenvalues, solve_lyapunov,
    solve_stein, solve_stein_near_identity, symmetric_eigen_range, symmetrized, unreachable_modes,
};
use crate::spectrum::closed_loop_spectrum;

/// Relative symmetry tolerance for Q and R (max |M - M'| against max |M|).
const SYMMETRY_TOL: f64 = 1e-10;
/// Iteration cap of the sign-function and doubling iterations (both converge quadratically,
/// so well-posed problems need 10 to 40 steps).
const MAX_ITER: usize = 100;
/// Newton refinement steps taken at most (each is accepted only if it lowers the residual).
const NEWTON_STEPS: usize = 2;
/// A solution whose relative residual is above this is reported as inaccurate.
const ACCEPTABLE_RESIDUAL: f64 = 1e-8;
/// A gain that a further Newton step changes by at most this (relative) is optimal.
const OPTIMAL_GAIN_CHANGE: f64 = 1e-10;
/// A gain that a further Newton step still changes by more than this is refused.
const REFUSED_GAIN_CHANGE: f64 = 1e-6;
/// Relative size of a negative eigenvalue of X that shows X is not the stabilizing solution.
const INDEFINITE_X: f64 = 1e-2;
/// Newton steps taken at most to finish an iteration that stopped short of the optimum.
const POLISH_STEPS: usize = 30;
/// A gain with a column smaller than its norm by more than this factor is finished in
/// coordinates that make its columns alike ([`column_scaling`]), so that the small entries
/// are as accurate as the large ones (very expensive control: the arm's gain tends to 0 as
/// `sqrt(q1 / r)` while the pendulum's stays finite).
const SPREAD_GAIN: f64 = 1e4;
/// The largest scaling of a state coordinate: a gain column smaller than `||K||` by more is
/// taken as zero.
const MAX_STATE_SCALING: f64 = 1e100;
/// Weights more unbalanced than this factor (either way, see [`Problem::log10_cheapness`]) make
/// a failed solve the fault of the imbalance.
const BALANCED_WEIGHTS: f64 = 1e6;

/// Solution of an algebraic Riccati equation and the gain it defines.
#[derive(Debug, Clone, PartialEq)]
pub struct RiccatiSolution {
    /// The stabilizing solution X (n x n, symmetric positive semi-definite).
    pub x: DMatrix<f64>,
    /// The optimal gain (m x n) for `u = -K x`: `R^-1 B' X` (continuous) or
    /// `(R + B' X B)^-1 B' X A` (discrete).
    pub k: DMatrix<f64>,
    /// Eigenvalues of `A - B K` (s-plane for [`care`], z-plane for [`dare`]), sorted by real
    /// part, then imaginary part.
    pub closed_loop_eigenvalues: Vec<Complex<f64>>,
    /// Relative residual `||Res(X)||_F / (sum of the Frobenius norms of the terms of Res)`.
    ///
    /// Continuous: `Res = A'X + XA - XGX + Q` with `G = B R^-1 B'`, and the denominator is
    /// `||Q|| + 2 ||A'X|| + ||XGX||`. Discrete: `Res = A'XA - A'XB (R + B'XB)^-1 B'XA + Q - X`,
    /// and the denominator is `||Q|| + ||X|| + ||A'XA|| + ||A'XB (R + B'XB)^-1 B'XA||`.
    /// Values near 1e-16 mean X is exact to the precision of its own terms. For badly
    /// conditioned problems (a weakly controllable unstable mode, so a huge K) even the exact
    /// X rounded to doubles has a residual of about `eps ||A - BK|| ||X||` (continuous) or
    /// `eps ||A - BK||^2 ||X||` (discrete) over the same denominator, which can exceed 1e-12.
    pub residual: f64,
}

/// Validated Riccati data shared by both equations (Q and R symmetrized).
struct Problem {
    n: usize,
    a: DMatrix<f64>,
    b: DMatrix<f64>,
    q: DMatrix<f64>,
    r: DMatrix<f64>,
    chol_r: Cholesky<f64, Dyn>,
    /// `B R^-1 B'`.
    g: DMatrix<f64>,
    discrete: bool,
    /// The power of 2 that Q and R were divided by (about ||R||): the gain depends only on
    /// the ratio of the weights, and the normalized problem is the same for every common
    /// scaling of Q and R, so the solvers see it in one range. X is scaled back at the end.
    scale: f64,
    /// `log10(||Q|| ||B R^-1 B'|| / ||A||^2)`, unchanged by a common scaling of the weights:
    /// far above 0 is very cheap control, far below very expensive control.
    log10_cheapness: f64,
}

impl Problem {
    fn new(
        a: &DMatrix<f64>,
        b: &DMatrix<f64>,
        q: &DMatrix<f64>,
        r: &DMatrix<f64>,
        discrete: bool,
    ) -> Result<Self, DesignError> {
        let (n, m) = check_system(a, b)?;
        check_shape("Q", q, n, n)?;
        check_shape("R", r, m, m)?;

        // R: symmetric positive definite.
        let asym = asymmetry(r);
        if asym > SYMMETRY_TOL * r.amax() {
            return Err(DesignError::RNotSymmetric { asymmetry: asym });
        }
        let r = symmetrized(r);
        if m == 1 && r[(0, 0)] <= 0.0 {
            return Err(DesignError::RNotPositive { value: r[(0, 0)] });
        }
        // A power of 2, so the scaling is exact: X and the residual of the normalized problem
        // are exactly those of the given one, and a default R = 1 stays bit for bit as it was.
        let r_scale = power_of_two_near(r.norm());
        let r_normalized = &r / r_scale;
        let Some(chol) = Cholesky::new(r_normalized.clone()) else {
            let (min, _) = symmetric_eigen_range(&r)?;
            return Err(DesignError::RNotPositiveDefinite {
                min_eigenvalue: min,
            });
        };

        // Q: symmetric positive semi-definite (to rounding).
        let asym = asymmetry(q);
        if asym > SYMMETRY_TOL * q.amax() {
            return Err(DesignError::QNotSymmetric { asymmetry: asym });
        }
        let q_normalized = symmetrized(q) / r_scale;
        if q_normalized.iter().any(|v| !v.is_finite()) {
            return Err(DesignError::Overflow {
                what: "Q / ||R|| (the weights differ by more than the range of doubles)",
            });
        }
        let g_normalized = symmetrized(&(b * chol.solve(&b.transpose())));

        // How cheap the control is, independent of a common scaling of the weights, in
        // logarithms: the ratio overflows for weights near the ends of the double range
        // (r = 1e-300), and an overflow must not pass for balanced weights. (An A of zero
        // sets no scale: taken as balanced.)
        let log10_cheapness =
            match log10_norm(&q_normalized) + log10_norm(&g_normalized) - 2.0 * log10_norm(a) {
                c if c.is_nan() || a.norm() == 0.0 => 0.0,
                c => c,
            };
        let (scale, r, q, g) = (r_scale, r_normalized, q_normalized, g_normalized);
        let (qmin, qmax) = symmetric_eigen_range(&q)?;
        if qmin < -100.0 * n as f64 * EPS * qmax {
            return Err(DesignError::QNotPositiveSemidefinite {
                min_eigenvalue: qmin,
            });
        }

        let p = Problem {
            n,
            a: a.clone(),
            b: b.clone(),
            q,
            r,
            chol_r: chol,
            g,
            discrete,
            scale,
            log10_cheapness,
        };
        // Stabilizability of (A, B) and detectability of (A, Q): the modes the input cannot
        // reach, and the modes Q cannot see, must be strictly stable.
        for eigenvalue in unreachable_modes(&p.a, &p.b)? {
            if !p.strictly_stable(eigenvalue) {
                return Err(DesignError::NotStabilizable {
                    eigenvalue,
                    discrete,
                });
            }
        }
        for eigenvalue in unreachable_modes(&p.a.transpose(), &p.q)? {
            if !p.strictly_stable(eigenvalue) {
                return Err(DesignError::NotDetectable {
                    eigenvalue,
                    discrete,
                });
            }
        }
        Ok(p)
    }

    /// Whether a mode of A is stable with a margin of sqrt(eps) (relative to ||A|| in
    /// continuous time, to 1 in discrete time): an exactly marginal mode computed with
    /// rounding must not pass as stable.
    fn strictly_stable(&self, lambda: Complex<f64>) -> bool {
        let margin = EPS.sqrt();
        if self.discrete {
            lambda.norm() < 1.0 - margin
        } else {
            lambda.re < -margin * self.a.norm()
        }
    }

    /// Refuses closed-loop eigenvalues of which one is not stable (no margin: they are the
    /// computed result).
    fn stabilizing(&self, closed_loop: &[Complex<f64>]) -> Result<(), DesignError> {
        let stable = |lambda: &Complex<f64>| {
            if self.discrete {
                lambda.norm() < 1.0
            } else {
                lambda.re < 0.0
            }
        };
        match closed_loop.iter().find(|e| !stable(e)) {
            Some(&eigenvalue) => Err(DesignError::UnstableClosedLoop {
                eigenvalue,
                discrete: self.discrete,
            }),
            None => Ok(()),
        }
    }

    /// The error to report when every method failed: for very cheap or very expensive control,
    /// that imbalance (the checks passed, so a stabilizing solution exists, and a "no
    /// stabilizing solution" from the failed solvers would mislead: a Hamiltonian or
    /// symplectic eigenvalue within rounding of the boundary is then a mode the weights move
    /// by less than rounding); else `e`.
    fn unsolved(&self, e: DesignError) -> DesignError {
        if self.log10_cheapness.abs() <= BALANCED_WEIGHTS.log10() {
            e
        } else {
            DesignError::UnbalancedWeights {
                log10_cheapness: self.log10_cheapness,
                discrete: self.discrete,
            }
        }
    }

    /// Checks the final X and packs the solution.
    fn finish(
        &self,
        x: DMatrix<f64>,
        k: DMatrix<f64>,
        residual: f64,
    ) -> Result<RiccatiSolution, DesignError> {
        if x.iter().chain(k.iter()).any(|v| !v.is_finite()) || !residual.is_finite() {
            return Err(DesignError::Overflow {
                what: "the Riccati solution",
            });
        }
        let closed_loop_eigenvalues = closed_loop_spectrum(&self.a, &self.b, &k)?.poles;
        self.stabilizing(&closed_loop_eigenvalues)?;
        // The stabilizing solution is positive semi-definite; a computed X of an
        // ill-conditioned problem is so only up to its error in the small eigenvalues, so
        // only a clearly indefinite X (another solution of the equation) is refused.
        let (xmin, xmax) = symmetric_eigen_range(&x)?;
        if xmin < -INDEFINITE_X * xmax {
            return Err(DesignError::SolutionNotPositiveSemidefinite {
                min_eigenvalue: xmin,
            });
        }
        if residual > ACCEPTABLE_RESIDUAL {
            return Err(DesignError::Inaccurate { residual });
        }
        Ok(RiccatiSolution {
            x: x * self.scale,
            k,
            closed_loop_eigenvalues,
            residual,
        })
    }
}

fn relative(res: &DMatrix<f64>, denominator: f64) -> f64 {
    let num = res.norm();
    if num == 0.0 { 0.0 } else { num / denominator }
}

// ---------------------------------------------------------------------------------------------
// Continuous time
// ---------------------------------------------------------------------------------------------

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
fn hamiltonian(p: &Problem) -> DMatrix<f64> {
    let n = p.n;
    let mut h = DMatrix::zeros(2 * n, 2 * n);
    h.view_mut((0, 0), (n, n)).copy_from(&p.a);
    h.view_mut((0, n), (n, n)).copy_from(&(-&p.g));
    h.view_mut((n, 0), (n, n)).copy_from(&(-&p.q));
    h.view_mut((n, n), (n, n)).copy_from(&(-p.a.transpose()));
    h
}

fn care_solve(p: &Problem, h: &DMatrix<f64>) -> Result<RiccatiSolution, DesignError> {
    let s = matrix_sign(h)?;
    refine(p, graph_of_stable_subspace(&s, p.n)?)
}

/// Newton steps from a computed X of either equation (Kleinman in continuous time, Hewer
/// in discrete time, each in correction form: `F' D + D F = -Res(X)`, `D - F' D F = Res(X)`
/// with `F = A - B K(X)`), up to [`NEWTON_STEPS`] while they shrink the residual; then the
/// optimality check, and the checked solution.
fn refine(p: &Problem, mut x: DMatrix<f64>) -> Result<RiccatiSolution, DesignError> {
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
fn optimal(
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
fn log10_norm(m: &DMatrix<f64>) -> f64 {
    let largest = m.amax();
    if largest == 0.0 {
        return f64::NEG_INFINITY;
    }
    largest.log10() + (m / largest).norm().log10()
}

/// The power of 2 nearest to `x` (1 for 0 or a non-finite x).
fn power_of_two_near(x: f64) -> f64 {
    if !(x.is_finite() && x > 0.0) {
        return 1.0;
    }
    // The cast is of a number in -1075..=1024.
    2f64.powi((x.log2().round() as i32).clamp(-1000, 1000))
}

/// `||K_new - K|| / max(||K||, ||K_new||)` (0 for two zero gains).
fn gain_change(k: &DMatrix<f64>, k_new: &DMatrix<f64>) -> f64 {
    let size = k.norm().max(k_new.norm());
    if size == 0.0 {
        0.0
    } else {
        (k_new - k).norm() / size
    }
}

/// Refuses a gain that one more Newton step would still change by more than
/// [`REFUSED_GAIN_CHANGE`].
fn check_optimal(k: &DMatrix<f64>, k_next: &DMatrix<f64>) -> Result<(), DesignError> {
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
fn care_residual(p: &Problem, x: &DMatrix<f64>) -> (DMatrix<f64>, f64, DMatrix<f64>) {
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
fn matrix_sign(h: &DMatrix<f64>) -> Result<DMatrix<f64>, DesignError> {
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
fn graph_of_stable_subspace(s: &DMatrix<f64>, n: usize) -> Result<DMatrix<f64>, DesignError> {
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

// ---------------------------------------------------------------------------------------------
// Discrete time
// ---------------------------------------------------------------------------------------------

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

fn dare_solve(p: &Problem) -> Result<RiccatiSolution, DesignError> {
    refine(p, doubling(p)?)
}

/// `Res(X) = A'XA - A'XB (R + B'XB)^-1 B'XA + Q - X`, its relative size and K(X).
fn dare_residual(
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
fn doubling(p: &Problem) -> Result<DMatrix<f64>, DesignError> {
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
fn unit_circle_eigenvalue(p: &Problem) -> Result<Option<DesignError>, DesignError> {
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

// ---------------------------------------------------------------------------------------------
// Weights too unbalanced for the direct solvers
// ---------------------------------------------------------------------------------------------

/// The exponents `j` of the neighbouring problems `R' = 4^j R` tried, nearest first:
/// 1, -1, 2, -2, ... 40, -40.
fn neighbour_exponents() -> impl Iterator<Item = i32> {
    (1..=40).flat_map(|k| [k, -k])
}

/// The solution of `p` by continuation from a neighbouring problem (the same A, B and Q, with
/// R scaled by a power of 4), for weights so unbalanced (very cheap or very expensive
/// control) that the sign function or the doubling iteration fails on `p` itself.
///
/// The nearest neighbour the direct solvers can solve gives a gain; it is carried back to R
/// by Newton's method in gain form (Kleinman 1968, Hewer 1971) through the problems in
/// between, a factor of 4 in R at a time, so each Newton run starts near its solution. Any
/// LQR gain stabilizes (A, B), and Newton's method converges monotonically to the
/// stabilizing solution from any stabilizing gain; it needs neither the Hamiltonian nor
/// `B R^-1 B'`, which are what the imbalance spoils (in discrete time X stays bounded as
/// R -> 0, the gain tending to the minimum-energy deadbeat gain, so a tiny R is harmless).
fn from_a_neighbour(p: &Problem) -> Result<RiccatiSolution, DesignError> {
    if p.n > KRONECKER_MAX_N {
        return Err(DesignError::NotConverged {
            what: "Riccati (no Newton steps for n > 24)",
            iterations: 0,
        });
    }
    let with_r_times = |j: i32| {
        let ratio = 4f64.powi(j);
        Problem::new(&p.a, &p.b, &p.q, &(&p.r * ratio), p.discrete)
    };
    let (start, solution) = neighbour_exponents()
        .find_map(|j| {
            let neighbour = with_r_times(j).ok()?;
            let solution = if p.discrete {
                dare_solve(&neighbour)
            } else {
                care_solve(&neighbour, &hamiltonian(&neighbour))
            };
            Some((j, solution.ok()?))
        })
        .ok_or(DesignError::NotConverged {
            what: "Riccati (no neighbouring problem solved)",
            iterations: neighbour_exponents().count(),
        })?;
    let mut k = solution.k;
    let mut x = DMatrix::zeros(p.n, p.n);
    let step = if start > 0 { -1 } else { 1 };
    let mut j = start;
    while j != 0 {
        j += step;
        let stage = if j == 0 { None } else { Some(with_r_times(j)?) };
        (x, k) = newton_in_gain_form(stage.as_ref().unwrap_or(p), k)?;
    }
    // Not `refine`: its correction-form steps would move a converged gain along the flat
    // directions of the cost (Ts = 2 s), away from the cheap-control limit.
    let residual = residual(p, &x)?;
    optimal(p, x, residual)
}

/// Newton's method from a stabilizing gain K: X of the cost of `u = -K x`, from
/// `F'X + XF = -(Q + K'RK)` (continuous) or `X - F'XF = Q + K'RK` (discrete) with
/// `F = A - B K`, then the gain of that X, until the gain no longer changes; returns X and
/// its gain.
fn newton_in_gain_form(
    p: &Problem,
    k0: DMatrix<f64>,
) -> Result<(DMatrix<f64>, DMatrix<f64>), DesignError> {
    let mut k = k0;
    let mut previous = f64::INFINITY;
    for _ in 0..MAX_ITER {
        let cost = symmetrized(&(&p.q + k.transpose() * &p.r * &k));
        let d = column_scaling(&k);
        let x = cost_of_gain(p, &k, &cost, d.as_deref())?;
        let k_new = residual(p, &x)?.2;
        let change = match &d {
            Some(d) => gain_change(&scaled_columns(&k, d), &scaled_columns(&k_new, d)),
            None => gain_change(&k, &k_new),
        };
        if change.is_nan() {
            return Err(DesignError::NotOptimal { change });
        }
        // Converged, or down to the rounding noise of the step (no longer contracting).
        if change <= OPTIMAL_GAIN_CHANGE || (change < 1e-8 && change >= previous) {
            return Ok((x, k_new));
        }
        previous = change;
        k = k_new;
    }
    Err(DesignError::NotConverged {
        what: "Riccati (Newton from a stabilizing gain)",
        iterations: MAX_ITER,
    })
}

/// X of the cost of the gain K, the closed loop being `F = A - B K` and the weight
/// `C = Q + K'RK`: `F'X + XF = -C` (continuous) or `X - F'XF = C` (discrete, solved from
/// `F - I = (A - I) - B K`, which keeps the digits of the slow modes), in the coordinates
/// `x = D z` when a scaling D is given (`D^-1 F D` and `D C D`, then `X = D^-1 X_z D^-1`; D is
/// made of powers of 2, so the change of coordinates itself is exact).
fn cost_of_gain(
    p: &Problem,
    k: &DMatrix<f64>,
    cost: &DMatrix<f64>,
    d: Option<&[f64]>,
) -> Result<DMatrix<f64>, DesignError> {
    let f = if p.discrete {
        &p.a - DMatrix::<f64>::identity(p.n, p.n) - &p.b * k
    } else {
        &p.a - &p.b * k
    };
    let solve = |f: &DMatrix<f64>, c: &DMatrix<f64>| {
        if p.discrete {
            solve_stein_near_identity(f, c)
        } else {
            solve_lyapunov(f, &(-c))
        }
    };
    let Some(d) = d else {
        return Ok(symmetrized(&solve(&f, cost)?));
    };
    let f_z = DMatrix::from_fn(p.n, p.n, |i, j| f[(i, j)] * d[j] / d[i]);
    let cost_z = DMatrix::from_fn(p.n, p.n, |i, j| cost[(i, j)] * d[i] * d[j]);
    if f_z.iter().chain(cost_z.iter()).any(|v| !v.is_finite()) {
        return Err(DesignError::Overflow {
            what: "the Newton step in scaled coordinates",
        });
    }
    let x_z = solve(&f_z, &cost_z)?;
    Ok(symmetrized(&DMatrix::from_fn(p.n, p.n, |i, j| {
        x_z[(i, j)] / d[i] / d[j]
    })))
}

/// For a gain whose columns differ in size by more than [`SPREAD_GAIN`], the scaling of the
/// state coordinates that makes them alike: `d_j`, the power of 2 nearest
/// `||K|| / ||K e_j||` (at least 1, at most [`MAX_STATE_SCALING`]). None for any other gain.
fn column_scaling(k: &DMatrix<f64>) -> Option<Vec<f64>> {
    let size = k.norm();
    if !(size.is_finite() && size > 0.0) {
        return None;
    }
    let ratios: Vec<f64> = k
        .column_iter()
        .map(|c| (size / c.norm()).clamp(1.0, MAX_STATE_SCALING))
        .collect();
    if ratios.iter().all(|&r| r <= SPREAD_GAIN) {
        return None;
    }
    Some(ratios.into_iter().map(power_of_two_near).collect())
}

/// `K D`: the gain in the coordinates `x = D z`.
fn scaled_columns(k: &DMatrix<f64>, d: &[f64]) -> DMatrix<f64> {
    DMatrix::from_fn(k.nrows(), k.ncols(), |i, j| k[(i, j)] * d[j])
}

/// The residual of either equation, its relative size and the gain of X.
fn residual(
    p: &Problem,
    x: &DMatrix<f64>,
) -> Result<(DMatrix<f64>, f64, DMatrix<f64>), DesignError> {
    if p.discrete {
        dare_residual(p, x)
    } else {
        Ok(care_residual(p, x))
    }
}

/// The Newton step in correction form for either equation (see `care_solve`, `dare_solve`).
fn newton_correction(
    p: &Problem,
    k: &DMatrix<f64>,
    res: &DMatrix<f64>,
) -> Result<DMatrix<f64>, DesignError> {
    let f = &p.a - &p.b * k;
    if p.discrete {
        solve_stein(&f, res)
    } else {
        solve_lyapunov(&f, &(-res))
    }
}

// ---------------------------------------------------------------------------------------------
// python-control style wrappers
// ---------------------------------------------------------------------------------------------

/// Gain, Riccati solution and closed-loop eigenvalues `(K, X, E)`, as python-control returns
/// them from `lqr` and `dlqr`.
pub type LqrDesign = (DMatrix<f64>, DMatrix<f64>, Vec<Complex<f64>>);

/// Continuous LQR in python-control's shape: `(K, X, E)` from [`care`].
///
/// # Errors
///
/// Those of [`care`].
pub fn lqr(
    a: &DMatrix<f64>,
    b: &DMatrix<f64>,
    q: &DMatrix<f64>,
    r: &DMatrix<f64>,
) -> Result<LqrDesign, DesignError> {
    let s = care(a, b, q, r)?;
    Ok((s.k, s.x, s.closed_loop_eigenvalues))
}

/// Discrete LQR in python-control's shape: `(K, X, E)` from [`dare`] (E in the z-plane).
///
/// # Errors
///
/// Those of [`dare`].
pub fn dlqr(
    ad: &DMatrix<f64>,
    bd: &DMatrix<f64>,
    q: &DMatrix<f64>,
    r: &DMatrix<f64>,
) -> Result<LqrDesign, DesignError> {
    let s = dare(ad, bd, q, r)?;
    Ok((s.k, s.x, s.closed_loop_eigenvalues))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sign_of_a_matrix() {
        // T diag(2, -3) T^-1 has sign T diag(1, -1) T^-1.
        let t = DMatrix::from_row_slice(2, 2, &[1.0, 2.0, 0.5, 3.0]);
        let t_inv = t.clone().try_inverse().unwrap();
        let d = DMatrix::from_row_slice(2, 2, &[2.0, 0.0, 0.0, -3.0]);
        let s = matrix_sign(&(&t * d * &t_inv)).unwrap();
        let expected = &t * DMatrix::from_row_slice(2, 2, &[1.0, 0.0, 0.0, -1.0]) * &t_inv;
        assert!((s - expected).norm() < 1e-14);
        // A singular matrix has no sign.
        let singular = DMatrix::from_row_slice(2, 2, &[1.0, 1.0, 1.0, 1.0]);
        assert!(matches!(
            matrix_sign(&singular),
            Err(DesignError::Singular { .. })
        ));
    }
}
