//! State-feedback design for linear time-invariant systems `x' = A x + B u` (or
//! `x[k+1] = A x[k] + B u[k]`): pole placement, continuous and discrete LQR, and
//! zero-order-hold discretization, on dynamically sized [`nalgebra`] matrices.
//!
//! The controller FMU calls this crate at initialization, so nothing here panics: every
//! function that can fail returns a [`DesignError`] whose message names the problem in design
//! terms ("R must be positive (got -1)", "the pair (A, B) is not controllable ...").
//! The feedback convention is `u = -K x` throughout, with K an m x n matrix.
//!
//! # Methods
//!
//! | function | method | reference |
//! |---|---|---|
//! | [`place`] | Ackermann's formula; LU solve with the controllability matrix, real characteristic polynomial, Horner evaluation | J. Ackermann, "Der Entwurf linearer Regelungssysteme im Zustandsraum", Regelungstechnik 20, 1972 |
//! | [`care`] | Newton iteration for the sign of the Hamiltonian matrix with determinant scaling; graph of the stable invariant subspace by least squares; Newton-Kleinman refinement | R. Byers, "Solving the algebraic Riccati equation with the matrix sign function", Linear Algebra Appl. 85, 1987; J. D. Roberts, "Linear model reduction and solution of the algebraic Riccati equation by use of the sign function", Int. J. Control 32, 1980 (report 1971); D. L. Kleinman, "On an iterative technique for Riccati equation computations", IEEE Trans. Autom. Control 13, 1968 |
//! | [`dare`] | Structure-preserving doubling algorithm; Newton-Hewer refinement | E. K.-W. Chu, H.-Y. Fan, W.-W. Lin, C.-S. Wang, "Structure-preserving algorithms for periodic discrete-time algebraic Riccati equations", Int. J. Control 77, 2004; E. K.-W. Chu, H.-Y. Fan, W.-W. Lin, "A structure-preserving doubling algorithm for continuous-time algebraic Riccati equations", Linear Algebra Appl. 396, 2005; G. A. Hewer, "An iterative technique for the computation of the steady state gains for the discrete optimal regulator", IEEE Trans. Autom. Control 16, 1971 |
//! | [`c2d_zoh`] | exponential of the augmented matrix `[[A, B], [0, 0]] ts` (nalgebra's Pade scaling and squaring) | C. F. Van Loan, "Computing integrals involving the matrix exponential", IEEE Trans. Autom. Control 23, 1978 |
//! | [`rank`], [`condition_number`] | singular values | |
//! | stabilizability / detectability checks | orthogonal (Arnoldi) basis of the reachable subspace, spectrum of A on its complement | the Kalman decomposition; P. Van Dooren, "The generalized eigenstructure problem in linear system theory", IEEE Trans. Autom. Control 26, 1981 |
//!
//! The Newton refinements solve their Lyapunov/Stein equations in Kronecker form (an
//! n^2 x n^2 LU solve), which is simple and exact enough for the n <= ~10 systems this crate
//! is meant for; it is skipped above n = 24.
//!
//! # Example
//!
//! ```
//! use nalgebra::DMatrix;
//! use state_feedback::{c2d_zoh, care, dare};
//!
//! // Double integrator, continuous and 10 ms discrete LQR with Q = I, R = 1.
//! let a = DMatrix::from_row_slice(2, 2, &[0.0, 1.0, 0.0, 0.0]);
//! let b = DMatrix::from_row_slice(2, 1, &[0.0, 1.0]);
//! let q = DMatrix::identity(2, 2);
//! let r = DMatrix::from_element(1, 1, 1.0);
//! let cont = care(&a, &b, &q, &r)?;
//! assert!((cont.k[(0, 0)] - 1.0).abs() < 1e-12); // K = [1, sqrt(3)]
//! assert!((cont.k[(0, 1)] - 3f64.sqrt()).abs() < 1e-12);
//! let (ad, bd) = c2d_zoh(&a, &b, 0.01)?;
//! let disc = dare(&ad, &bd, &q, &r)?;
//! assert!(disc.closed_loop_eigenvalues.iter().all(|z| z.norm() < 1.0));
//! assert!(disc.residual < 1e-12);
//! # Ok::<(), state_feedback::DesignError>(())
//! ```

#![cfg_attr(
    not(test),
    deny(clippy::unwrap_used, clippy::expect_used, clippy::panic)
)]
#![warn(missing_docs)]

mod discrete;
mod error;
mod linalg;
mod place;
mod riccati;
mod spectrum;

pub use discrete::{c2d_zoh, z_to_s};
pub use error::{DesignError, format_g};
pub use linalg::{closed_loop_poles, condition_number, controllability_matrix, rank};
pub use place::place;
pub use riccati::{RiccatiSolution, care, dare};
pub use spectrum::{Spectrum, closed_loop_spectrum};

/// Re-exported so callers need not name `num-complex` themselves.
pub use nalgebra::Complex;
