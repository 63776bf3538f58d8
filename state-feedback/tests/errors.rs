//! Every way a design can be refused: the right error variant, and a message that names the
//! problem.

use nalgebra::{Complex, DMatrix, DVector};
use state_feedback::{
    DesignError, c2d_zoh, care, closed_loop_poles, condition_number, controllability_matrix, dare,
    place, rank,
};

fn diag(v: &[f64]) -> DMatrix<f64> {
    DMatrix::from_diagonal(&DVector::from_column_slice(v))
}

fn scalar(v: f64) -> DMatrix<f64> {
    DMatrix::from_element(1, 1, v)
}

fn col(v: &[f64]) -> DMatrix<f64> {
    DMatrix::from_column_slice(v.len(), 1, v)
}

fn c(re: f64, im: f64) -> Complex<f64> {
    Complex::new(re, im)
}

/// A 4-state pendulum-like system (structure of docs/model.md section 4, rounded numbers).
fn plant() -> (DMatrix<f64>, DMatrix<f64>) {
    #[rustfmt::skip]
    let a = DMatrix::from_row_slice(4, 4, &[
        0.0, 0.0, 1.0, 0.0,
        0.0, 0.0, 0.0, 1.0,
        0.0, -5.98, -0.0527, 0.0,
        0.0, 57.6, 0.0451, 0.0,
    ]);
    (a, col(&[0.0, 0.0, 2.88, -2.47]))
}

fn good_poles() -> [Complex<f64>; 4] {
    [c(-2.0, 1.0), c(-2.0, -1.0), c(-5.0, 3.0), c(-5.0, -3.0)]
}

#[track_caller]
fn assert_message<T: std::fmt::Debug>(
    result: Result<T, DesignError>,
    words: &[&str],
) -> DesignError {
    let err = result.expect_err("the design must be refused");
    let msg = err.to_string();
    for w in words {
        assert!(msg.contains(w), "message {msg:?} lacks {w:?}");
    }
    err
}

// --- pole placement ----------------------------------------------------------------------

#[test]
fn place_refuses_a_system_without_input() {
    // Kt = 0: the motor produces no torque, B = 0.
    let (a, _) = plant();
    let err = assert_message(
        place(&a, &col(&[0.0; 4]), &good_poles()),
        &["not controllable", "rank 0 < 4"],
    );
    assert_eq!(err, DesignError::NotControllable { rank: 0, n: 4 });
}

#[test]
fn place_refuses_an_uncontrollable_mode() {
    let a = diag(&[-1.0, 1.0, 2.0, 3.0]);
    let b = col(&[1.0, 0.0, 1.0, 1.0]);
    let err = place(&a, &b, &good_poles()).unwrap_err();
    assert_eq!(
        err.to_string(),
        "the pair (A, B) is not controllable (controllability matrix rank 3 < 4)"
    );
}

#[test]
fn place_refuses_bad_pole_sets() {
    let (a, b) = plant();
    let lonely = [c(-2.0, 1.0), c(-2.0, -1.0), c(-5.0, 3.0), c(-5.0, 3.0)];
    assert_message(
        place(&a, &b, &lonely),
        &[
            "not closed under complex conjugation",
            "-5+3j has no conjugate",
        ],
    );
    let unpaired = [c(-2.0, 1.0), c(-1.0, 0.0), c(-3.0, 0.0), c(-4.0, 0.0)];
    assert_message(place(&a, &b, &unpaired), &["-2+1j has no conjugate"]);
    let err = assert_message(
        place(&a, &b, &good_poles()[..2]),
        &["expected 4 desired poles", "got 2"],
    );
    assert_eq!(
        err,
        DesignError::WrongPoleCount {
            expected: 4,
            got: 2
        }
    );
    let mut five = good_poles().to_vec();
    five.push(c(-1.0, 0.0));
    assert!(matches!(
        place(&a, &b, &five),
        Err(DesignError::WrongPoleCount { got: 5, .. })
    ));
    let nan = [c(f64::NAN, 0.0), c(-1.0, 0.0), c(-2.0, 0.0), c(-3.0, 0.0)];
    assert_message(place(&a, &b, &nan), &["not finite"]);
    let inf = [
        c(-1.0, f64::INFINITY),
        c(-1.0, f64::NEG_INFINITY),
        c(-2.0, 0.0),
        c(-3.0, 0.0),
    ];
    assert!(matches!(
        place(&a, &b, &inf),
        Err(DesignError::NonFinitePole { .. })
    ));
}

#[test]
fn place_refuses_bad_matrices() {
    let (a, b) = plant();
    let mut bad_a = a.clone();
    bad_a[(2, 1)] = f64::NAN;
    let err = assert_message(
        place(&bad_a, &b, &good_poles()),
        &["A", "not a finite number", "row 3, column 2"],
    );
    assert_eq!(
        err,
        DesignError::NonFinite {
            name: "A",
            row: 2,
            col: 1
        }
    );
    let mut bad_b = b.clone();
    bad_b[3] = f64::INFINITY;
    assert!(matches!(
        place(&a, &bad_b, &good_poles()),
        Err(DesignError::NonFinite { name: "B", .. })
    ));
    let two_inputs = DMatrix::from_element(4, 2, 1.0);
    assert_message(
        place(&a, &two_inputs, &good_poles()),
        &["single input", "got 2"],
    );
    assert!(matches!(
        place(&a, &col(&[1.0, 2.0]), &good_poles()),
        Err(DesignError::ShapeMismatch { name: "B", .. })
    ));
    assert_message(
        place(&DMatrix::zeros(3, 4), &b, &good_poles()),
        &["A must be square", "3 x 4"],
    );
    assert!(matches!(
        place(&DMatrix::zeros(0, 0), &b, &[]),
        Err(DesignError::Empty { name: "A" })
    ));
}

// --- Riccati: weights --------------------------------------------------------------------

#[test]
fn riccati_refuses_nonpositive_r() {
    let (a, b) = plant();
    let q = DMatrix::identity(4, 4);
    let err = assert_message(care(&a, &b, &q, &scalar(-1.0)), &[]);
    assert_eq!(err.to_string(), "R must be positive (got -1)");
    assert_eq!(
        care(&a, &b, &q, &scalar(0.0)).unwrap_err(),
        DesignError::RNotPositive { value: 0.0 }
    );
    assert_eq!(
        dare(&a, &b, &q, &scalar(-2.5)).unwrap_err(),
        DesignError::RNotPositive { value: -2.5 }
    );
    // Two inputs: R must be symmetric positive definite.
    let b2 = DMatrix::from_fn(4, 2, |i, j| (i + j) as f64 - 1.5);
    assert_message(
        care(&a, &b2, &q, &diag(&[1.0, -1.0])),
        &["R is not symmetric positive definite", "min eigenvalue -1"],
    );
    let r_asym = DMatrix::from_row_slice(2, 2, &[1.0, 0.5, 0.0, 1.0]);
    assert_message(dare(&a, &b2, &q, &r_asym), &["R is not symmetric"]);
    assert!(matches!(
        care(&a, &b2, &q, &scalar(1.0)),
        Err(DesignError::ShapeMismatch { name: "R", .. })
    ));
}

#[test]
fn riccati_refuses_bad_q() {
    let (a, b) = plant();
    let r = scalar(1.0);
    let mut q_asym = DMatrix::identity(4, 4);
    q_asym[(0, 1)] = 0.5;
    assert_message(care(&a, &b, &q_asym, &r), &["Q is not symmetric", "0.5"]);
    assert!(matches!(
        dare(&a, &b, &q_asym, &r),
        Err(DesignError::QNotSymmetric { .. })
    ));
    let q_indef = diag(&[1.0, 1.0, 1.0, -0.5]);
    let err = care(&a, &b, &q_indef, &r).unwrap_err();
    assert_eq!(
        err.to_string(),
        "Q is not symmetric positive semi-definite (min eigenvalue -0.5)"
    );
    assert!(matches!(
        dare(&a, &b, &q_indef, &r),
        Err(DesignError::QNotPositiveSemidefinite { .. })
    ));
    let mut q_nan = DMatrix::identity(4, 4);
    q_nan[(3, 3)] = f64::NAN;
    assert_message(
        care(&a, &b, &q_nan, &r),
        &[
            "Q has an entry that is not a finite number",
            "row 4, column 4",
        ],
    );
    assert!(matches!(
        care(&a, &b, &DMatrix::identity(3, 3), &r),
        Err(DesignError::ShapeMismatch { name: "Q", .. })
    ));
}

#[test]
fn riccati_refuses_nan_in_the_model() {
    let (mut a, b) = plant();
    a[(0, 0)] = f64::NAN;
    let q = DMatrix::identity(4, 4);
    assert!(matches!(
        care(&a, &b, &q, &scalar(1.0)),
        Err(DesignError::NonFinite {
            name: "A",
            row: 0,
            col: 0
        })
    ));
    assert!(matches!(
        dare(&a, &b, &q, &scalar(1.0)),
        Err(DesignError::NonFinite { name: "A", .. })
    ));
}

// --- Riccati: stabilizability and detectability -----------------------------------------

#[test]
fn riccati_refuses_a_system_without_input() {
    // B = 0 (Kt = 0) with the unstable pendulum: nothing can stabilize it.
    let (a, _) = plant();
    let q = DMatrix::identity(4, 4);
    let err = assert_message(
        care(&a, &col(&[0.0; 4]), &q, &scalar(1.0)),
        &["not stabilizable", "Re >= 0"],
    );
    assert!(matches!(
        err,
        DesignError::NotStabilizable {
            discrete: false,
            ..
        }
    ));
    let (ad, _) = c2d_zoh(&a, &col(&[0.0; 4]), 0.001).unwrap();
    let err = assert_message(
        dare(&ad, &col(&[0.0; 4]), &q, &scalar(1.0)),
        &["not stabilizable", "|z| >= 1"],
    );
    assert!(matches!(
        err,
        DesignError::NotStabilizable { discrete: true, .. }
    ));
}

#[test]
fn riccati_refuses_an_unstable_mode_neither_controlled_nor_weighted() {
    // Mode 1 is unstable, the input does not reach it and Q does not see it.
    let a = diag(&[1.0, -1.0]);
    let b = col(&[0.0, 1.0]);
    let q = diag(&[0.0, 1.0]);
    let err = care(&a, &b, &q, &scalar(1.0)).unwrap_err();
    assert_eq!(
        err,
        DesignError::NotStabilizable {
            eigenvalue: c(1.0, 0.0),
            discrete: false
        }
    );
    let ad = diag(&[1.5, 0.5]);
    let err = dare(&ad, &b, &q, &scalar(1.0)).unwrap_err();
    assert_eq!(
        err,
        DesignError::NotStabilizable {
            eigenvalue: c(1.5, 0.0),
            discrete: true
        }
    );
}

#[test]
fn riccati_refuses_an_unstable_mode_that_q_ignores() {
    // Controllable, but Q puts no weight on the unstable mode 1: the optimal control would
    // leave it unstable.
    let a = diag(&[1.0, -1.0]);
    let b = col(&[1.0, 1.0]);
    let q = diag(&[0.0, 1.0]);
    let err = assert_message(
        care(&a, &b, &q, &scalar(1.0)),
        &["not detectable", "the mode 1 ", "Q"],
    );
    assert_eq!(
        err,
        DesignError::NotDetectable {
            eigenvalue: c(1.0, 0.0),
            discrete: false
        }
    );
    // The same with Q = 0 in the scalar case.
    assert!(matches!(
        care(&scalar(1.0), &scalar(1.0), &scalar(0.0), &scalar(1.0)),
        Err(DesignError::NotDetectable { .. })
    ));
    let ad = diag(&[2.0, 0.5]);
    let err = assert_message(
        dare(&ad, &b, &q, &scalar(1.0)),
        &["not detectable", "|z| >= 1"],
    );
    assert_eq!(
        err,
        DesignError::NotDetectable {
            eigenvalue: c(2.0, 0.0),
            discrete: true
        }
    );
}

#[test]
fn riccati_refuses_a_marginal_mode_that_q_ignores() {
    // Double integrator weighting only the velocity: the position mode (s = 0) is on the
    // imaginary axis and unobserved, so no stabilizing solution exists.
    let a = DMatrix::from_row_slice(2, 2, &[0.0, 1.0, 0.0, 0.0]);
    let b = col(&[0.0, 1.0]);
    let q = diag(&[0.0, 1.0]);
    let err = assert_message(
        care(&a, &b, &q, &scalar(1.0)),
        &["no stabilizing solution", "not detectable"],
    );
    assert!(
        matches!(err, DesignError::NotDetectable { discrete: false, eigenvalue } if eigenvalue.norm() < 1e-8)
    );
    // Its sampled version has the mode on the unit circle.
    let (ad, bd) = c2d_zoh(&a, &b, 0.1).unwrap();
    let err = dare(&ad, &bd, &q, &scalar(1.0)).unwrap_err();
    assert!(
        matches!(err, DesignError::NotDetectable { discrete: true, eigenvalue } if (eigenvalue.norm() - 1.0).abs() < 1e-8)
    );
    // An undamped oscillator with Q = 0: modes +-1j on the axis.
    let osc = DMatrix::from_row_slice(2, 2, &[0.0, 1.0, -1.0, 0.0]);
    let err = care(&osc, &b, &DMatrix::zeros(2, 2), &scalar(1.0)).unwrap_err();
    assert!(
        matches!(err, DesignError::NotDetectable { eigenvalue, .. } if (eigenvalue.im.abs() - 1.0).abs() < 1e-12)
    );
}

#[test]
fn riccati_refuses_a_numerically_marginal_problem() {
    // q = 1e-40 on an integrator: the stabilizing solution X = sqrt(q r) = 1e-20 exists and
    // its closed-loop pole -1e-20 is representable, so it is returned (only problems that
    // truly have no stabilizing solution are refused).
    let s = care(&scalar(0.0), &scalar(1.0), &scalar(1e-40), &scalar(1.0)).unwrap();
    assert!((s.x[(0, 0)] - 1e-20).abs() < 1e-34 && (s.k[(0, 0)] - 1e-20).abs() < 1e-34);
    // In discrete time the pole would be 1 - 1e-20, which rounds to the unit circle: the
    // solution exists, and the weights (q = 1e-40 beside r = 1) are what is refused.
    let err = assert_message(
        dare(&scalar(1.0), &scalar(1.0), &scalar(1e-40), &scalar(1.0)),
        &["a stabilizing solution exists", "very expensive", "lower R"],
    );
    assert!(matches!(
        err,
        DesignError::UnbalancedWeights { discrete: true, .. }
    ));
}

// --- discretization and helpers ------------------------------------------------------------

#[test]
fn zoh_refuses_bad_sample_times() {
    let (a, b) = plant();
    for ts in [0.0, -0.001, f64::NAN, f64::INFINITY] {
        let err = c2d_zoh(&a, &b, ts).unwrap_err();
        assert!(matches!(err, DesignError::InvalidSampleTime { .. }), "{ts}");
        assert!(
            err.to_string()
                .contains("sample time must be finite and > 0")
        );
    }
    assert_message(c2d_zoh(&a, &b, 1e15), &["sample time is too large"]);
    let mut bad = a.clone();
    bad[(1, 1)] = f64::NEG_INFINITY;
    assert!(matches!(
        c2d_zoh(&bad, &b, 0.001),
        Err(DesignError::NonFinite {
            name: "A",
            row: 1,
            col: 1
        })
    ));
    assert!(matches!(
        c2d_zoh(&a, &DMatrix::zeros(4, 0), 0.001),
        Err(DesignError::Empty { name: "B" })
    ));
    // exp(1000) overflows.
    assert_message(c2d_zoh(&scalar(1000.0), &scalar(1.0), 1.0), &["overflowed"]);
}

#[test]
fn helpers_refuse_bad_shapes() {
    let (a, b) = plant();
    assert!(matches!(
        closed_loop_poles(&a, &b, &DMatrix::zeros(1, 3)),
        Err(DesignError::ShapeMismatch { name: "K", .. })
    ));
    assert!(matches!(
        controllability_matrix(&a, &DMatrix::zeros(3, 1)),
        Err(DesignError::ShapeMismatch { name: "B", .. })
    ));
    assert!(matches!(
        rank(&DMatrix::from_element(2, 2, f64::NAN), None),
        Err(DesignError::NonFinite { .. })
    ));
    assert!(matches!(
        rank(&a, Some(f64::NAN)),
        Err(DesignError::InvalidTolerance { .. })
    ));
    assert!(matches!(
        condition_number(&DMatrix::zeros(0, 0)),
        Err(DesignError::Empty { .. })
    ));
}

#[test]
fn every_message_is_a_sentence() {
    // Errors that the cases above do not produce, displayed once, so every Display arm runs.
    let z = c(0.0, 0.0);
    let all = [
        DesignError::SubspaceNotGraph,
        DesignError::UnstableClosedLoop {
            eigenvalue: c(0.1, 2.0),
            discrete: false,
        },
        DesignError::UnstableClosedLoop {
            eigenvalue: c(1.1, 0.0),
            discrete: true,
        },
        DesignError::SolutionNotPositiveSemidefinite {
            min_eigenvalue: -3.0,
        },
        DesignError::NotConverged {
            what: "Riccati (doubling)",
            iterations: 100,
        },
        DesignError::Inaccurate { residual: 1e-6 },
        DesignError::Singular { what: "R + B'XB" },
        DesignError::DecompositionFailed {
            what: "singular value decomposition",
        },
        DesignError::Overflow {
            what: "the matrix exponential",
        },
        DesignError::BoundaryEigenvalue {
            eigenvalue: z,
            rounding: 1e-12,
            discrete: false,
        },
        DesignError::NotOptimal { change: 1e-3 },
    ];
    for e in all {
        let msg = e.to_string();
        assert!(msg.len() > 15 && !msg.contains("{"), "{msg}");
        assert!(std::error::Error::source(&e).is_none());
    }
    assert_eq!(
        DesignError::NotConverged {
            what: "Riccati (doubling)",
            iterations: 100
        }
        .to_string(),
        "the Riccati (doubling) iteration did not converge (stopped after 100 steps)"
    );
}
