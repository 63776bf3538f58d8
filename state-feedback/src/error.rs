//! The error type of every design function, with messages meant for the person who chose the
//! design parameters.

use nalgebra::Complex;

/// Why a controller design could not be computed.
///
/// `Display` says what is wrong in the terms of the design (matrices, poles, modes), so the
/// message can be shown to a user as it is.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum DesignError {
    /// A matrix that must have at least one row and column is empty.
    #[error("{name} must not be empty")]
    Empty {
        /// Which matrix (`"A"`, `"B"`, ...).
        name: &'static str,
    },
    /// A matrix that must be square is not.
    #[error("{name} must be square (got {rows} x {cols})")]
    NotSquare {
        /// Which matrix.
        name: &'static str,
        /// Its number of rows.
        rows: usize,
        /// Its number of columns.
        cols: usize,
    },
    /// A matrix does not have the shape that A and B imply.
    #[error(
        "{name} must be {expected_rows} x {expected_cols} to match A and B (got {rows} x {cols})"
    )]
    ShapeMismatch {
        /// Which matrix.
        name: &'static str,
        /// Rows it must have.
        expected_rows: usize,
        /// Columns it must have.
        expected_cols: usize,
        /// Rows it has.
        rows: usize,
        /// Columns it has.
        cols: usize,
    },
    /// A matrix entry is NaN or infinite (row and column are 0-based here, 1-based in the message).
    #[error(
        "{name} has an entry that is not a finite number (NaN or infinity) at row {}, column {}",
        .row + 1,
        .col + 1
    )]
    NonFinite {
        /// Which matrix.
        name: &'static str,
        /// 0-based row of the first bad entry.
        row: usize,
        /// 0-based column of the first bad entry.
        col: usize,
    },
    /// Pole placement was asked for a system with more (or fewer) than one input.
    #[error("pole placement needs a single input: B must have 1 column (got {inputs})")]
    NotSingleInput {
        /// Number of columns of B.
        inputs: usize,
    },
    /// (A, B) is not controllable, so the poles cannot be placed.
    #[error("the pair (A, B) is not controllable (controllability matrix rank {rank} < {n})")]
    NotControllable {
        /// Numerical rank of the controllability matrix.
        rank: usize,
        /// Number of states.
        n: usize,
    },
    /// The number of desired poles differs from the number of states.
    #[error("expected {expected} desired poles (one per state), got {got}")]
    WrongPoleCount {
        /// Number of states.
        expected: usize,
        /// Number of poles given.
        got: usize,
    },
    /// A desired pole is NaN or infinite.
    #[error("desired pole {} is not finite", fmt_complex(*.pole))]
    NonFinitePole {
        /// The pole.
        pole: Complex<f64>,
    },
    /// A complex desired pole has no conjugate partner, so no real gain can place it.
    #[error(
        "desired poles are not closed under complex conjugation: {} has no conjugate",
        fmt_complex(*.pole)
    )]
    PolesNotConjugate {
        /// The pole without a partner.
        pole: Complex<f64>,
    },
    /// A tolerance argument is negative or not finite.
    #[error("the tolerance must be finite and >= 0 (got {})", fmt_num(*.tol))]
    InvalidTolerance {
        /// The tolerance given.
        tol: f64,
    },
    /// R is not symmetric.
    #[error("R is not symmetric (max |R - R'| = {})", fmt_num(*.asymmetry))]
    RNotSymmetric {
        /// Largest |R - R'| entry.
        asymmetry: f64,
    },
    /// A scalar R is zero or negative.
    #[error("R must be positive (got {})", fmt_num(*.value))]
    RNotPositive {
        /// The value of R.
        value: f64,
    },
    /// A matrix R is not positive definite.
    #[error("R is not symmetric positive definite (min eigenvalue {})", fmt_num(*.min_eigenvalue))]
    RNotPositiveDefinite {
        /// Smallest eigenvalue of R.
        min_eigenvalue: f64,
    },
    /// Q is not symmetric.
    #[error("Q is not symmetric (max |Q - Q'| = {})", fmt_num(*.asymmetry))]
    QNotSymmetric {
        /// Largest |Q - Q'| entry.
        asymmetry: f64,
    },
    /// Q has a negative eigenvalue.
    #[error(
        "Q is not symmetric positive semi-definite (min eigenvalue {})",
        fmt_num(*.min_eigenvalue)
    )]
    QNotPositiveSemidefinite {
        /// Smallest eigenvalue of Q.
        min_eigenvalue: f64,
    },
    /// The sample time is not a finite positive number.
    #[error("the sample time must be finite and > 0 (got {})", fmt_num(*.ts))]
    InvalidSampleTime {
        /// The sample time given.
        ts: f64,
    },
    /// `A ts` is so large that the matrix exponential cannot be evaluated safely.
    #[error(
        "the sample time is too large for this system: [A B] ts has 1-norm {}; \
         use a smaller sample time",
        fmt_num(*.norm)
    )]
    SampleTimeTooLarge {
        /// 1-norm of the scaled augmented matrix `[[A, B], [0, 0]] ts`.
        norm: f64,
    },
    /// A mode that the input cannot reach is not asymptotically stable.
    #[error(
        "no stabilizing solution: (A, B) is not stabilizable (the mode {} is {} and \
         the input cannot reach it)",
        fmt_complex(*.eigenvalue),
        boundary_words(*.discrete)
    )]
    NotStabilizable {
        /// Eigenvalue of the uncontrollable mode (s-plane, or z-plane if `discrete`).
        eigenvalue: Complex<f64>,
        /// Whether the design is discrete-time.
        discrete: bool,
    },
    /// A mode that Q does not weight is not asymptotically stable.
    #[error(
        "no stabilizing solution: (A, Q) is not detectable (the mode {} is {} and Q \
         does not weight it, so the optimal control leaves it alone; give it weight \
         in Q)",
        fmt_complex(*.eigenvalue),
        boundary_words(*.discrete)
    )]
    NotDetectable {
        /// Eigenvalue of the unweighted mode (s-plane, or z-plane if `discrete`).
        eigenvalue: Complex<f64>,
        /// Whether the design is discrete-time.
        discrete: bool,
    },
    /// The Hamiltonian matrix (continuous) or the symplectic pencil (discrete) has an
    /// eigenvalue on the stability boundary, so no stabilizing solution exists.
    #[error("{}", boundary_eigenvalue(*.eigenvalue, *.rounding, *.discrete))]
    BoundaryEigenvalue {
        /// The offending eigenvalue.
        eigenvalue: Complex<f64>,
        /// Its distance to the boundary below which it counts as on it (the rounding level).
        rounding: f64,
        /// Whether the design is discrete-time.
        discrete: bool,
    },
    /// The stable invariant subspace cannot be written as the graph `[I; X]`.
    #[error("no stabilizing solution: the stable invariant subspace cannot be written as [I; X]")]
    SubspaceNotGraph,
    /// The computed closed loop is not stable.
    #[error(
        "no stabilizing solution: the computed closed loop A - B K has the \
         eigenvalue {}, which is {}",
        fmt_complex(*.eigenvalue),
        boundary_words(*.discrete)
    )]
    UnstableClosedLoop {
        /// An eigenvalue of A - B K on or outside the stability boundary.
        eigenvalue: Complex<f64>,
        /// Whether the design is discrete-time.
        discrete: bool,
    },
    /// The computed Riccati solution is not positive semi-definite.
    #[error(
        "no stabilizing solution: the computed X is not positive semi-definite (min eigenvalue {})",
        fmt_num(*.min_eigenvalue)
    )]
    SolutionNotPositiveSemidefinite {
        /// Smallest eigenvalue of X.
        min_eigenvalue: f64,
    },
    /// An iteration did not reach its tolerance.
    #[error("the {what} iteration did not converge (stopped after {iterations} steps)")]
    NotConverged {
        /// Which iteration.
        what: &'static str,
        /// Steps taken.
        iterations: usize,
    },
    /// A Newton step from the computed gain still changes it: the gain is not optimal.
    #[error(
        "the Riccati iteration did not reach the optimal gain (a Newton step still \
         changes K by {} relative); the problem is too ill-conditioned",
        fmt_num(*.change)
    )]
    NotOptimal {
        /// Relative change of K in that step.
        change: f64,
    },
    /// Q and `B R^-1 B'` so different in size (very cheap or very expensive control) that no
    /// method reaches the stabilizing solution, which exists, accurately in double precision.
    #[error("{}", unbalanced_weights(*.log10_cheapness))]
    UnbalancedWeights {
        /// `log10(||Q|| ||B R^-1 B'|| / ||A||^2)` (unchanged by a common scaling of Q and R;
        /// a logarithm, as the ratio itself can be beyond the range of doubles).
        log10_cheapness: f64,
        /// Whether the design is discrete-time.
        discrete: bool,
    },
    /// The Riccati solution was computed but its residual is too large to trust.
    #[error(
        "the Riccati solution is not accurate (relative residual {}); the problem \
         is too ill-conditioned",
        fmt_num(*.residual)
    )]
    Inaccurate {
        /// Relative residual (see [`crate::RiccatiSolution::residual`]).
        residual: f64,
    },
    /// A matrix that has to be inverted (by a solve) is singular.
    #[error("{what} is singular")]
    Singular {
        /// Which matrix.
        what: &'static str,
    },
    /// An eigenvalue or singular value decomposition did not converge.
    #[error("the {what} did not converge")]
    DecompositionFailed {
        /// Which decomposition.
        what: &'static str,
    },
    /// A result overflowed to infinity or NaN.
    #[error("{what} overflowed (the result is not a finite number)")]
    Overflow {
        /// Which result.
        what: &'static str,
    },
}

/// The message of [`DesignError::BoundaryEigenvalue`].
fn boundary_eigenvalue(eigenvalue: Complex<f64>, rounding: f64, discrete: bool) -> String {
    if discrete {
        format!(
            "no stabilizing solution: the symplectic pencil has the eigenvalue {} (|z| = {}), \
             within the rounding error {} of the unit circle",
            fmt_complex(eigenvalue),
            fmt_num(eigenvalue.norm()),
            fmt_num(rounding)
        )
    } else {
        format!(
            "no stabilizing solution: the Hamiltonian matrix has the eigenvalue {}, whose real \
             part is within the rounding error {} of the imaginary axis",
            fmt_complex(eigenvalue),
            fmt_num(rounding)
        )
    }
}

/// The message of [`DesignError::UnbalancedWeights`].
fn unbalanced_weights(log10_cheapness: f64) -> String {
    let cheap = log10_cheapness > 0.0;
    format!(
        "a stabilizing solution exists ((A, B) is stabilizable and (A, Q) detectable), but the \
         weights are too unbalanced to compute it accurately in double precision: \
         ||Q|| ||B R^-1 B'|| / ||A||^2 = {} (very {} control); {} R beside Q by a few orders of \
         magnitude",
        fmt_power_of_ten(log10_cheapness),
        if cheap { "cheap" } else { "expensive" },
        if cheap { "raise" } else { "lower" },
    )
}

fn boundary_words(discrete: bool) -> &'static str {
    if discrete {
        "not inside the unit circle (|z| >= 1)"
    } else {
        "not in the open left half-plane (Re >= 0)"
    }
}

/// A number the way C's `%g` prints it: 6 significant digits, trailing zeros removed, an
/// exponent (`1e-20`, `-2.1234e+09`) below 1e-4 and from 1e6 on (`-1`, `0.52556`, `inf`).
pub fn format_g(x: f64) -> String {
    if !x.is_finite() {
        return if x.is_nan() {
            "nan".to_owned()
        } else if x > 0.0 {
            "inf".to_owned()
        } else {
            "-inf".to_owned()
        };
    }
    if x == 0.0 {
        return "0".to_owned();
    }
    // The decimal exponent after rounding to 6 significant digits decides the form.
    let sci = format!("{x:.5e}");
    let Some((mantissa, exponent)) = sci.split_once('e') else {
        return sci;
    };
    let exponent: i32 = exponent.parse().unwrap_or(0);
    if (-4..6).contains(&exponent) {
        // The cast is of a number in 0..=9.
        let decimals = (5 - exponent) as usize;
        trim_zeros(&format!("{x:.decimals$}"))
    } else {
        let sign = if exponent < 0 { '-' } else { '+' };
        format!("{}e{sign}{:02}", trim_zeros(mantissa), exponent.abs())
    }
}

pub(crate) fn fmt_num(x: f64) -> String {
    format_g(x)
}

/// `10^e` in the short form, or as `1e<N>` where it is beyond the range of doubles.
fn fmt_power_of_ten(e: f64) -> String {
    let x = 10f64.powf(e);
    if x.is_finite() && x > f64::MIN_POSITIVE {
        fmt_num(x)
    } else {
        format!("1e{:+}", e.round())
    }
}

fn trim_zeros(s: &str) -> String {
    if s.contains('.') {
        s.trim_end_matches('0').trim_end_matches('.').to_owned()
    } else {
        s.to_owned()
    }
}

/// A complex number the way control engineers write it: `-2+1j`, `7.58885`.
pub(crate) fn fmt_complex(c: Complex<f64>) -> String {
    if c.im == 0.0 {
        fmt_num(c.re)
    } else {
        let sign = if c.im < 0.0 { '-' } else { '+' };
        format!("{}{sign}{}j", fmt_num(c.re), fmt_num(c.im.abs()))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn numbers_are_short() {
        assert_eq!(fmt_num(-1.0), "-1");
        assert_eq!(fmt_num(-0.5), "-0.5");
        assert_eq!(fmt_num(0.52556), "0.52556");
        assert_eq!(fmt_num(7.588_851_234), "7.58885");
        assert_eq!(fmt_num(1e-20), "1e-20");
        assert_eq!(fmt_num(-0.0), "0");
        assert_eq!(format_g(1e-300), "1e-300");
        assert_eq!(format_g(-2.1234e9), "-2.1234e+09");
        assert_eq!(format_g(999_999.5), "1e+06");
        assert_eq!(format_g(123_456.0), "123456");
        assert_eq!(format_g(1e-4), "0.0001");
        assert_eq!(format_g(f64::NEG_INFINITY), "-inf");
        assert_eq!(fmt_complex(Complex::new(-2.0, 1.0)), "-2+1j");
        assert_eq!(fmt_complex(Complex::new(-5.0, -3.0)), "-5-3j");
    }

    #[test]
    fn messages_match_the_brief() {
        let e = DesignError::NotControllable { rank: 3, n: 4 };
        assert_eq!(
            e.to_string(),
            "the pair (A, B) is not controllable (controllability matrix rank 3 < 4)"
        );
        let e = DesignError::RNotPositive { value: -1.0 };
        assert_eq!(e.to_string(), "R must be positive (got -1)");
        let e = DesignError::QNotPositiveSemidefinite {
            min_eigenvalue: -0.5,
        };
        assert_eq!(
            e.to_string(),
            "Q is not symmetric positive semi-definite (min eigenvalue -0.5)"
        );
        let e = DesignError::PolesNotConjugate {
            pole: Complex::new(-2.0, 1.0),
        };
        assert_eq!(
            e.to_string(),
            "desired poles are not closed under complex conjugation: -2+1j has no conjugate"
        );
    }
}
