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

mod continuous;
mod discrete;
mod unbalanced;

pub use continuous::care;
use continuous::*;
pub use discrete::dare;
use discrete::*;
use unbalanced::*;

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
