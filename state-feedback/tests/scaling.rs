//! LQR gains do not change when Q and R are scaled by a common factor (the cost is only
//! multiplied by it): care and dare must return the same K for every factor from 1e-12 to
//! 1e12, and every returned gain must be optimal (small residual, stabilizing).

use nalgebra::{DMatrix, DVector};
use state_feedback::{DesignError, RiccatiSolution, c2d_zoh, care, dare};

mod common;
use common::pendulum;

const WEIGHTS: [[f64; 4]; 3] = [
    [1.0, 1.0, 1.0, 1.0],
    [15.0, 1.0, 1.0, 1.0],
    [100.0, 20.0, 10.0, 1.0],
];

fn factors() -> impl Iterator<Item = f64> {
    (-12..=12).step_by(2).map(|e| 10f64.powi(e))
}

fn relative(k: &DMatrix<f64>, reference: &DMatrix<f64>) -> f64 {
    (k - reference).amax() / reference.amax()
}

/// The largest relative change of the gain `design(Q, R)` under a common scaling of Q and
/// R by each of [`factors`], over [`WEIGHTS`] (R = 1); every change must be below `bound`.
/// `case` opens each failure message.
fn worst_change_under_scaling(
    case: &str,
    bound: f64,
    design: impl Fn(&DMatrix<f64>, &DMatrix<f64>) -> Result<RiccatiSolution, DesignError>,
) -> f64 {
    let mut worst: f64 = 0.0;
    for w in WEIGHTS {
        let q = DMatrix::from_diagonal(&DVector::from_column_slice(&w));
        let r = DMatrix::from_element(1, 1, 1.0);
        let reference = design(&q, &r).unwrap().k;
        for f in factors() {
            let s = design(&(&q * f), &(&r * f))
                .unwrap_or_else(|e| panic!("{case}Q = {w:?} x {f:e}, R = {f:e}: {e}"));
            let change = relative(&s.k, &reference);
            worst = worst.max(change);
            assert!(change < bound, "{case}x {f:e}: {} vs {reference}", s.k);
        }
    }
    worst
}

#[test]
fn care_gain_is_invariant_under_a_common_scaling() {
    let (a, b) = pendulum();
    let worst = worst_change_under_scaling("", 1e-10, |q, r| care(&a, &b, q, r));
    println!("care: worst relative change of K under common scaling {worst:.2e}");
}

#[test]
fn dare_gain_is_invariant_under_a_common_scaling() {
    let (a, b) = pendulum();
    let mut worst: f64 = 0.0;
    // Ts = 2 s (an unstable mode growing 3.9e6-fold per sample) is left out: there the
    // doubling iteration's result depends chaotically on the last bits of the weights.
    for ts in [1e-3, 1e-2, 0.1, 0.5] {
        let (ad, bd) = c2d_zoh(&a, &b, ts).unwrap();
        let case = format!("Ts {ts}, ");
        worst = worst.max(worst_change_under_scaling(&case, 1e-6, |q, r| {
            dare(&ad, &bd, q, r)
        }));
    }
    println!("dare: worst relative change of K under common scaling {worst:.2e}");
}

/// Very cheap and very expensive discrete control: the weights' ratio from 1e-20 to 1e16,
/// where the doubling iteration alone fails (it works with B R^-1 B', which the ratio
/// spoils), and a sample period of 2 s (an unstable mode growing 3.9e6-fold per sample).
/// Every gain must be returned, stabilizing, with a small residual (but r = 1e16 at 2 s, which
/// is refused); and as R -> 0 the gain must settle to its cheap-control limit (X stays bounded
/// in discrete time).
#[test]
fn dare_solves_very_cheap_and_very_expensive_control() {
    let (a, b) = pendulum();
    let q = DMatrix::from_diagonal(&DVector::from_column_slice(&WEIGHTS[2]));
    for ts in [1e-3, 2.0] {
        let (ad, bd) = c2d_zoh(&a, &b, ts).unwrap();
        let mut cheapest: Option<DMatrix<f64>> = None;
        for e in [16, 14, 12, 10, 8, -8, -10, -12, -14, -16, -18, -20] {
            let r = DMatrix::from_element(1, 1, 10f64.powi(e));
            if ts == 2.0 && e == 16 {
                // The arm's closed-loop pole is within 1e-5 of the unit circle and the poles
                // of this loop are computed to 0.05 only: stability cannot be confirmed.
                let refused = dare(&ad, &bd, &q, &r);
                assert!(
                    matches!(refused, Err(DesignError::UnbalancedWeights { .. })),
                    "{refused:?}"
                );
                continue;
            }
            let s = dare(&ad, &bd, &q, &r).unwrap_or_else(|err| panic!("Ts {ts}, r 1e{e}: {err}"));
            assert!(
                s.residual < 1e-12,
                "Ts {ts}, r 1e{e}: residual {:e}",
                s.residual
            );
            assert!(s.closed_loop_eigenvalues.iter().all(|z| z.norm() < 1.0));
            if e <= -16 {
                let limit = cheapest.get_or_insert_with(|| s.k.clone());
                assert!(
                    relative(&s.k, limit) < 1e-8,
                    "Ts {ts}, r 1e{e}: {} vs {limit}",
                    s.k
                );
            }
        }
    }
}

/// Very cheap continuous control (r <= 1e-12 beside q up to 100): a fast pole runs away
/// like sqrt(q / r) and X is too ill-conditioned for double precision (scipy's own
/// solution has a relative residual of 5e-5 at r = 1e-12). The refusal says so and does
/// not claim that no stabilizing solution exists; down to r = 1e-10 the gain is returned.
#[test]
fn care_refuses_very_cheap_control_for_what_it_is() {
    let (a, b) = pendulum();
    let q = DMatrix::from_diagonal(&DVector::from_column_slice(&WEIGHTS[2]));
    for e in [-8, -10] {
        let r = DMatrix::from_element(1, 1, 10f64.powi(e));
        let s = care(&a, &b, &q, &r).unwrap_or_else(|err| panic!("r 1e{e}: {err}"));
        assert!(s.residual < 1e-10, "r 1e{e}: residual {:e}", s.residual);
        // The runaway gain: K1 -> -sqrt(q1 / r) as r -> 0.
        let k1 = -(WEIGHTS[2][0] / r[(0, 0)]).sqrt();
        assert!(
            (s.k[(0, 0)] - k1).abs() < 1e-6 * k1.abs(),
            "{} vs {k1}",
            s.k
        );
    }
    for e in [-12, -16, -20] {
        let r = DMatrix::from_element(1, 1, 10f64.powi(e));
        match care(&a, &b, &q, &r) {
            Err(err @ DesignError::UnbalancedWeights { .. }) => {
                let text = err.to_string();
                assert!(
                    text.contains("very cheap control") && text.contains("raise R"),
                    "{text}"
                );
                assert!(!text.contains("no stabilizing solution"), "{text}");
            }
            other => panic!("r 1e{e}: {other:?}"),
        }
    }
}

/// Very expensive control (r up to 1e28 beside q1 = 100): the arm's gain tends to 0 like
/// sqrt(q1 / r) while the pendulum's stays finite, so K spans up to 15 orders of magnitude
/// and a normwise-accurate K can be wrong in every digit of K1. The exact oracle: the arm angle
/// is an integrator (A's first column is zero), and the return-difference equality at s = 0
/// (z = 1) gives K1^2 r = q1 in continuous time and K1^2 (r + B'XB) = q1 in discrete time.
#[test]
fn very_expensive_control_gives_every_entry_of_the_gain() {
    let (a, b) = pendulum();
    let q1 = WEIGHTS[2][0];
    let q = DMatrix::from_diagonal(&DVector::from_column_slice(&WEIGHTS[2]));
    let (ad, bd) = c2d_zoh(&a, &b, 1e-3).unwrap();
    let mut worst: f64 = 0.0;
    for e in [8, 12, 16, 20, 24, 28] {
        let r = 10f64.powi(e);
        let rm = DMatrix::from_element(1, 1, r);
        let s = care(&a, &b, &q, &rm).unwrap_or_else(|err| panic!("care r 1e{e}: {err}"));
        let k1 = -(q1 / r).sqrt();
        let continuous = (s.k[(0, 0)] / k1 - 1.0).abs();
        let s = dare(&ad, &bd, &q, &rm).unwrap_or_else(|err| panic!("dare r 1e{e}: {err}"));
        let k1 = -(q1 / (r + (bd.transpose() * &s.x * &bd)[(0, 0)])).sqrt();
        let discrete = (s.k[(0, 0)] / k1 - 1.0).abs();
        worst = worst.max(continuous).max(discrete);
        assert!(
            continuous < 1e-12 && discrete < 1e-12,
            "r 1e{e}: K1 off by {continuous:e} (care), {discrete:e} (dare)"
        );
    }
    println!("very expensive control: worst relative error of K1 {worst:.2e}");
}

/// Beyond what double precision can resolve (the closed-loop pole the arm's gain places,
/// about -5e-19 at r = 1e40, is below the rounding of the Hamiltonian's eigenvalues), the
/// design is refused as too expensive, not as having no stabilizing solution (it has one).
#[test]
fn control_too_expensive_for_double_precision_is_refused_for_what_it_is() {
    let (a, b) = pendulum();
    let q = DMatrix::from_diagonal(&DVector::from_column_slice(&WEIGHTS[2]));
    let (ad, bd) = c2d_zoh(&a, &b, 1e-3).unwrap();
    for e in [40, 100, 300] {
        let r = DMatrix::from_element(1, 1, 10f64.powi(e));
        for result in [care(&a, &b, &q, &r), dare(&ad, &bd, &q, &r)] {
            let err = result.expect_err("refused");
            let text = err.to_string();
            assert!(
                matches!(err, DesignError::UnbalancedWeights { .. })
                    && text.contains("very expensive control")
                    && text.contains("lower R")
                    && !text.contains("inf"),
                "r 1e{e}: {text}"
            );
        }
    }
    // and very cheap control at the other end of the range of doubles
    for e in [-100, -300] {
        let r = DMatrix::from_element(1, 1, 10f64.powi(e));
        for result in [care(&a, &b, &q, &r), dare(&ad, &bd, &q, &r)] {
            let text = result.expect_err("refused").to_string();
            assert!(
                text.contains("very cheap control") && !text.contains("inf"),
                "r 1e{e}: {text}"
            );
        }
    }
}
