//! Linear-algebra building blocks: argument checks, rank and conditioning, eigenvalues,
//! reachable subspaces (for the controllability, stabilizability and detectability tests) and
//! the small Lyapunov/Stein solvers used by the Newton refinements.

use nalgebra::{Complex, DMatrix, DVector, SVD, Schur, SymmetricEigen};

use crate::error::DesignError;

pub(crate) const EPS: f64 = f64::EPSILON;

/// Iteration cap for nalgebra's QR-type decompositions (0 would mean "no cap", which could
/// spin for ever on pathological input).
fn decomposition_cap(dim: usize) -> usize {
    1000 + 100 * dim
}

// ---------------------------------------------------------------------------------------------
// Argument checks
// ---------------------------------------------------------------------------------------------

pub(crate) fn check_finite(name: &'static str, m: &DMatrix<f64>) -> Result<(), DesignError> {
    for col in 0..m.ncols() {
        for row in 0..m.nrows() {
            if !m[(row, col)].is_finite() {
                return Err(DesignError::NonFinite { name, row, col });
            }
        }
    }
    Ok(())
}

/// A square, non-empty, finite matrix; returns its size.
pub(crate) fn check_square(name: &'static str, m: &DMatrix<f64>) -> Result<usize, DesignError> {
    if m.nrows() == 0 || m.ncols() == 0 {
        return Err(DesignError::Empty { name });
    }
    if m.nrows() != m.ncols() {
        return Err(DesignError::NotSquare {
            name,
            rows: m.nrows(),
            cols: m.ncols(),
        });
    }
    check_finite(name, m)?;
    Ok(m.nrows())
}

pub(crate) fn check_shape(
    name: &'static str,
    m: &DMatrix<f64>,
    rows: usize,
    cols: usize,
) -> Result<(), DesignError> {
    if m.nrows() != rows || m.ncols() != cols {
        return Err(DesignError::ShapeMismatch {
            name,
            expected_rows: rows,
            expected_cols: cols,
            rows: m.nrows(),
            cols: m.ncols(),
        });
    }
    check_finite(name, m)
}

/// A is n x n and B is n x m with m >= 1, both finite; returns (n, m).
pub(crate) fn check_system(
    a: &DMatrix<f64>,
    b: &DMatrix<f64>,
) -> Result<(usize, usize), DesignError> {
    let n = check_square("A", a)?;
    if b.ncols() == 0 {
        return Err(DesignError::Empty { name: "B" });
    }
    check_shape("B", b, n, b.ncols())?;
    Ok((n, b.ncols()))
}

/// Largest |M - M'| entry of a square matrix.
pub(crate) fn asymmetry(m: &DMatrix<f64>) -> f64 {
    (m - m.transpose()).amax()
}

/// `(M + M') / 2`, halved before the sum so that entries near the largest double do not
/// overflow (the same values otherwise: halving is exact).
pub(crate) fn symmetrized(m: &DMatrix<f64>) -> DMatrix<f64> {
    m * 0.5 + m.transpose() * 0.5
}

// ---------------------------------------------------------------------------------------------
// Rank, conditioning, controllability
// ---------------------------------------------------------------------------------------------

fn singular_values(m: &DMatrix<f64>) -> Result<DVector<f64>, DesignError> {
    let cap = decomposition_cap(m.nrows().max(m.ncols()));
    SVD::try_new(m.clone(), false, false, EPS, cap)
        .map(|svd| svd.singular_values)
        .ok_or(DesignError::DecompositionFailed {
            what: "singular value decomposition",
        })
}

/// Numerical rank of `m`: the number of singular values above `tol`.
///
/// With `tol = None` the tolerance is NumPy's default, `max(rows, cols) * eps * sigma_max`.
/// An empty matrix has rank 0.
///
/// # Errors
///
/// [`DesignError::NonFinite`] if `m` has a NaN or infinite entry,
/// [`DesignError::InvalidTolerance`] if `tol` is negative or not finite, and
/// [`DesignError::DecompositionFailed`] if the SVD does not converge.
pub fn rank(m: &DMatrix<f64>, tol: Option<f64>) -> Result<usize, DesignError> {
    check_finite("the matrix", m)?;
    if let Some(t) = tol
        && !(t.is_finite() && t >= 0.0)
    {
        return Err(DesignError::InvalidTolerance { tol: t });
    }
    if m.is_empty() {
        return Ok(0);
    }
    let sv = singular_values(m)?;
    let tol = tol.unwrap_or_else(|| m.nrows().max(m.ncols()) as f64 * EPS * sv.max());
    Ok(sv.iter().filter(|&&s| s > tol).count())
}

/// 2-norm condition number `sigma_max / sigma_min` of `m` (over its `min(rows, cols)`
/// singular values); `f64::INFINITY` if `m` is singular.
///
/// # Errors
///
/// [`DesignError::Empty`] for an empty matrix, [`DesignError::NonFinite`] if an entry is NaN
/// or infinite, [`DesignError::DecompositionFailed`] if the SVD does not converge.
pub fn condition_number(m: &DMatrix<f64>) -> Result<f64, DesignError> {
    if m.is_empty() {
        return Err(DesignError::Empty { name: "the matrix" });
    }
    check_finite("the matrix", m)?;
    let sv = singular_values(m)?;
    let (max, min) = (sv.max(), sv.min());
    Ok(if min == 0.0 { f64::INFINITY } else { max / min })
}

/// The controllability matrix `[B, A B, A^2 B, ..., A^(n-1) B]` (n x n m).
///
/// # Errors
///
/// [`DesignError::Empty`], [`DesignError::NotSquare`], [`DesignError::ShapeMismatch`] or
/// [`DesignError::NonFinite`] if A is not a finite square matrix or B is not a finite n x m
/// matrix with m >= 1.
///
/// # Examples
///
/// ```
/// use nalgebra::DMatrix;
/// use state_feedback::{controllability_matrix, rank};
///
/// // A double integrator driven by a force is controllable.
/// let a = DMatrix::from_row_slice(2, 2, &[0.0, 1.0, 0.0, 0.0]);
/// let b = DMatrix::from_row_slice(2, 1, &[0.0, 1.0]);
/// let co = controllability_matrix(&a, &b)?;
/// assert_eq!(co, DMatrix::from_row_slice(2, 2, &[0.0, 1.0, 1.0, 0.0]));
/// assert_eq!(rank(&co, None)?, 2);
/// # Ok::<(), state_feedback::DesignError>(())
/// ```
pub fn controllability_matrix(
    a: &DMatrix<f64>,
    b: &DMatrix<f64>,
) -> Result<DMatrix<f64>, DesignError> {
    let (n, m) = check_system(a, b)?;
    let mut co = DMatrix::zeros(n, n * m);
    let mut block = b.clone();
    for j in 0..n {
        co.view_mut((0, j * m), (n, m)).copy_from(&block);
        block = a * &block;
    }
    Ok(co)
}

// ---------------------------------------------------------------------------------------------
// Eigenvalues
// ---------------------------------------------------------------------------------------------

/// Sorts by real part, then imaginary part (a total order, so the result is deterministic).
pub(crate) fn sort_complex(v: &mut [Complex<f64>]) {
    v.sort_by(|x, y| x.re.total_cmp(&y.re).then(x.im.total_cmp(&y.im)));
}

/// Eigenvalues of a square finite matrix (real Schur form), sorted by [`sort_complex`].
pub(crate) fn eigenvalues(m: &DMatrix<f64>) -> Result<Vec<Complex<f64>>, DesignError> {
    if m.is_empty() {
        return Ok(Vec::new());
    }
    let schur = Schur::try_new(m.clone(), EPS, decomposition_cap(m.nrows())).ok_or(
        DesignError::DecompositionFailed {
            what: "eigenvalue (Schur) decomposition",
        },
    )?;
    let mut ev: Vec<Complex<f64>> = schur.complex_eigenvalues().iter().copied().collect();
    sort_complex(&mut ev);
    Ok(ev)
}

/// Smallest and largest-magnitude eigenvalue of a symmetric matrix.
pub(crate) fn symmetric_eigen_range(m: &DMatrix<f64>) -> Result<(f64, f64), DesignError> {
    if m.is_empty() {
        return Ok((0.0, 0.0));
    }
    let eig = SymmetricEigen::try_new(m.clone(), EPS, decomposition_cap(m.nrows())).ok_or(
        DesignError::DecompositionFailed {
            what: "symmetric eigenvalue decomposition",
        },
    )?;
    Ok((eig.eigenvalues.min(), eig.eigenvalues.amax()))
}

/// Eigenvalues of A - B K, sorted by real part, then imaginary part, computed so that they
/// stay accurate for high gains (see [`crate::closed_loop_spectrum`], which also estimates
/// their error).
///
/// In a discrete-time design these are z-plane values; map them with [`crate::z_to_s`].
///
/// # Errors
///
/// [`DesignError::Empty`], [`DesignError::NotSquare`], [`DesignError::ShapeMismatch`] or
/// [`DesignError::NonFinite`] if A is not finite n x n, B finite n x m, K finite m x n;
/// [`DesignError::DecompositionFailed`] if the eigenvalue iteration does not converge.
pub fn closed_loop_poles(
    a: &DMatrix<f64>,
    b: &DMatrix<f64>,
    k: &DMatrix<f64>,
) -> Result<Vec<Complex<f64>>, DesignError> {
    Ok(crate::spectrum::closed_loop_spectrum(a, b, k)?.poles)
}

// ---------------------------------------------------------------------------------------------
// Reachable subspace and hidden modes
// ---------------------------------------------------------------------------------------------

/// Orthogonalizes `v` against the orthonormal columns `basis` (twice, which is enough for
/// full accuracy with classical Gram-Schmidt).
fn orthogonalize(v: &mut DVector<f64>, basis: &[DVector<f64>]) {
    for _ in 0..2 {
        for q in basis {
            let c = q.dot(v);
            v.axpy(-c, q, 1.0);
        }
    }
}

/// Orthonormal basis (as columns) of the reachable subspace of (A, B): the smallest
/// A-invariant subspace containing range(B).
///
/// Built by block Arnoldi with deflation (an orthogonal staircase) rather than from the rank of
/// `[B AB ...]`, whose columns grow like `||A||^k` and hide small directions.
fn reachable_basis(a: &DMatrix<f64>, b: &DMatrix<f64>) -> Vec<DVector<f64>> {
    let n = a.nrows();
    let tol = 100.0 * n as f64 * EPS;
    let mut basis: Vec<DVector<f64>> = Vec::with_capacity(n);
    let mut candidates: Vec<DVector<f64>> = b.column_iter().map(|c| c.into_owned()).collect();
    let mut scale = b.norm();
    while !candidates.is_empty() && basis.len() < n {
        let mut added = Vec::new();
        for mut v in candidates {
            if basis.len() == n {
                break;
            }
            orthogonalize(&mut v, &basis);
            let norm = v.norm();
            if norm > tol * scale && norm > 0.0 {
                v /= norm;
                basis.push(v.clone());
                added.push(v);
            }
        }
        candidates = added.iter().map(|q| a * q).collect();
        scale = a.norm();
    }
    basis
}

/// Orthonormal basis of the orthogonal complement of the orthonormal `basis` in R^n.
fn orthogonal_complement(basis: &[DVector<f64>], n: usize) -> Vec<DVector<f64>> {
    let mut all = basis.to_vec();
    let mut out = Vec::with_capacity(n - basis.len());
    while all.len() < n {
        // The unit vector with the largest part outside the current span: its norm is at least
        // sqrt(1/n), so the normalization is always well conditioned.
        let mut best: Option<DVector<f64>> = None;
        for i in 0..n {
            let mut e = DVector::zeros(n);
            e[i] = 1.0;
            orthogonalize(&mut e, &all);
            if best.as_ref().is_none_or(|b| e.norm() > b.norm()) {
                best = Some(e);
            }
        }
        let Some(mut v) = best else { break };
        let norm = v.norm();
        if norm == 0.0 {
            break;
        }
        v /= norm;
        all.push(v.clone());
        out.push(v);
    }
    out
}

/// Eigenvalues of the modes of A that B cannot reach: the spectrum of A on the quotient by
/// the reachable subspace, `U2' A U2` with U2 an orthonormal basis of its complement.
///
/// For the modes that C (or Q) cannot see, call it with (A', C') (the unobservable subspace is
/// the orthogonal complement of the reachable subspace of the dual pair).
pub(crate) fn unreachable_modes(
    a: &DMatrix<f64>,
    b: &DMatrix<f64>,
) -> Result<Vec<Complex<f64>>, DesignError> {
    let n = a.nrows();
    let reach = reachable_basis(a, b);
    if reach.len() == n {
        return Ok(Vec::new());
    }
    let comp = orthogonal_complement(&reach, n);
    let u2 = DMatrix::from_columns(&comp);
    eigenvalues(&(u2.transpose() * a * &u2))
}

// ---------------------------------------------------------------------------------------------
// Lyapunov and Stein equations (Kronecker form)
// ---------------------------------------------------------------------------------------------

/// Largest state dimension for which the Newton refinement is run: the Kronecker systems
/// below are n^2 x n^2, so their LU costs O(n^6) flops and O(n^4) memory (n = 24 is a
/// 576 x 576 solve). Larger problems keep the unrefined solution.
pub(crate) const KRONECKER_MAX_N: usize = 24;

fn vec_of(m: &DMatrix<f64>) -> DVector<f64> {
    DVector::from_column_slice(m.as_slice())
}

fn solve_kronecker(
    op: DMatrix<f64>,
    rhs: &DMatrix<f64>,
    what: &'static str,
) -> Result<DMatrix<f64>, DesignError> {
    let n = rhs.nrows();
    let x = op
        .lu()
        .solve(&vec_of(rhs))
        .ok_or(DesignError::Singular { what })?;
    if x.iter().any(|v| !v.is_finite()) {
        return Err(DesignError::Singular { what });
    }
    Ok(symmetrized(&DMatrix::from_column_slice(n, n, x.as_slice())))
}

/// Solves the continuous Lyapunov equation `F' D + D F = C` for symmetric C, through
/// `(I kron F' + F' kron I) vec(D) = vec(C)`.
pub(crate) fn solve_lyapunov(
    f: &DMatrix<f64>,
    c: &DMatrix<f64>,
) -> Result<DMatrix<f64>, DesignError> {
    solve_kronecker(
        kronecker_sum(&f.transpose()),
        c,
        "the Lyapunov operator of the Newton step",
    )
}

/// The Kronecker sum `I kron M + M kron I`: the operator of `D -> M D + D M'` on `vec(D)`.
fn kronecker_sum(m: &DMatrix<f64>) -> DMatrix<f64> {
    let id = DMatrix::<f64>::identity(m.nrows(), m.nrows());
    id.kronecker(m) + m.kronecker(&id)
}

/// Solves the Stein (discrete Lyapunov) equation `D - F' D F = C` for symmetric C, through
/// `(I - F' kron F') vec(D) = vec(C)`.
pub(crate) fn solve_stein(f: &DMatrix<f64>, c: &DMatrix<f64>) -> Result<DMatrix<f64>, DesignError> {
    let n = f.nrows();
    let ft = f.transpose();
    let op = DMatrix::<f64>::identity(n * n, n * n) - ft.kronecker(&ft);
    solve_kronecker(op, c, "the Stein operator of the Newton step")
}

/// Solves the Stein equation `D - F' D F = C` for `F = I + E` given E, through
/// `-(I kron E' + E' kron I + E' kron E') vec(D) = vec(C)`: for a sampled system F is near the
/// identity, and forming `I - F' kron F'` would cancel the digits of E that carry the slow
/// modes (an arm pole at 1 - 1e-14 is F = 1 in double precision).
pub(crate) fn solve_stein_near_identity(
    e: &DMatrix<f64>,
    c: &DMatrix<f64>,
) -> Result<DMatrix<f64>, DesignError> {
    let et = e.transpose();
    let op = -(kronecker_sum(&et) + et.kronecker(&et));
    solve_kronecker(op, c, "the Stein operator of the Newton step")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rank_and_condition() {
        let m = DMatrix::from_row_slice(2, 3, &[1.0, 2.0, 3.0, 2.0, 4.0, 6.0]);
        assert_eq!(rank(&m, None), Ok(1));
        assert_eq!(rank(&DMatrix::<f64>::zeros(0, 3), None), Ok(0));
        assert_eq!(rank(&DMatrix::<f64>::identity(3, 3), Some(2.0)), Ok(0));
        assert!(matches!(
            rank(&m, Some(-1.0)),
            Err(DesignError::InvalidTolerance { .. })
        ));
        assert_eq!(condition_number(&m), Ok(f64::INFINITY));
        let d = DMatrix::from_diagonal(&DVector::from_vec(vec![4.0, -0.5]));
        assert!((condition_number(&d).unwrap() - 8.0).abs() < 1e-14);
        let mut nan = d.clone();
        nan[(1, 0)] = f64::NAN;
        assert!(matches!(
            condition_number(&nan),
            Err(DesignError::NonFinite { row: 1, col: 0, .. })
        ));
    }

    #[test]
    fn hidden_modes_of_a_diagonal_system() {
        // Mode 2 is not reached by B; mode -1 and 3 are.
        let a = DMatrix::from_diagonal(&DVector::from_vec(vec![-1.0, 2.0, 3.0]));
        let b = DMatrix::from_column_slice(3, 1, &[1.0, 0.0, 1.0]);
        let modes = unreachable_modes(&a, &b).unwrap();
        assert_eq!(modes.len(), 1);
        assert!((modes[0] - Complex::new(2.0, 0.0)).norm() < 1e-14);
        let b0 = DMatrix::zeros(3, 1);
        assert_eq!(unreachable_modes(&a, &b0).unwrap().len(), 3);
    }

    #[test]
    fn lyapunov_and_stein_solve_their_equations() {
        let f = DMatrix::from_row_slice(2, 2, &[-1.0, 2.0, 0.0, -3.0]);
        let c = DMatrix::from_row_slice(2, 2, &[1.0, 0.5, 0.5, 2.0]);
        let d = solve_lyapunov(&f, &c).unwrap();
        assert!((f.transpose() * &d + &d * &f - &c).norm() < 1e-14);
        let g = &f * 0.2;
        let d = solve_stein(&g, &c).unwrap();
        assert!((&d - g.transpose() * &d * &g - &c).norm() < 1e-14);
    }
}
