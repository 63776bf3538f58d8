//! Behaviour of the Dormand-Prince solver on problems with known solutions.

use std::cell::Cell;

use nalgebra::SVector;
use ode_solver::{DormandPrince, SolverError, Stats};

type V1 = SVector<f64, 1>;
type V2 = SVector<f64, 2>;

/// Uniform in [lo, hi), from a generator of fixed seed, so every run tests the same cases.
fn uniform(rng: &mut fastrand::Rng, lo: f64, hi: f64) -> f64 {
    lo + (hi - lo) * rng.f64()
}

fn decay(_t: f64, y: &V1) -> V1 {
    -y
}

/// y1' = y2, y2' = -y1: y = [cos t, -sin t] from [1, 0].
fn oscillator(_t: f64, y: &V2) -> V2 {
    V2::new(y[1], -y[0])
}

fn van_der_pol(_t: f64, y: &V2) -> V2 {
    V2::new(y[1], (1.0 - y[0] * y[0]) * y[1] - y[0])
}

fn bits<const N: usize>(v: &SVector<f64, N>) -> [u64; N] {
    core::array::from_fn(|i| v[i].to_bits())
}

#[test]
fn lands_exactly_on_t1_and_never_evaluates_outside() {
    let mut rng = fastrand::Rng::with_seed(11);
    for i in 0..2000 {
        let t0 = uniform(&mut rng, -1e3, 1e3);
        let len = 10f64.powf(uniform(&mut rng, -9.0, 2.0));
        let t1 = t0 + len;
        let tol = 10f64.powf(uniform(&mut rng, -12.0, -4.0));
        let mut s = DormandPrince::<2>::new(tol, tol);
        if i % 2 == 1 {
            // A carried step, bigger or smaller than the interval.
            s.set_h_next(len * uniform(&mut rng, 0.01, 3.0));
        }
        let (lo, hi, last) = (
            Cell::new(f64::INFINITY),
            Cell::new(f64::NEG_INFINITY),
            Cell::new(0.0),
        );
        let mut y = V2::new(1.0, 0.0);
        let st = s
            .integrate(
                |t, y| {
                    lo.set(lo.get().min(t));
                    hi.set(hi.get().max(t));
                    last.set(t);
                    V2::new(y[1], -y[0] + t.sin())
                },
                t0,
                t1,
                &mut y,
            )
            .unwrap();
        assert!(st.steps >= 1);
        assert_eq!(lo.get(), t0, "first evaluation at t0");
        assert_eq!(hi.get().to_bits(), t1.to_bits(), "interval [{t0}, {t1}]");
        assert_eq!(
            last.get().to_bits(),
            t1.to_bits(),
            "the last evaluation is at t1"
        );
        assert!(s.h_next() > 0.0 && s.h_next().is_finite());
    }
}

#[test]
fn zero_length_interval_is_a_no_op() {
    let mut s = DormandPrince::<1>::new(1e-8, 1e-8);
    s.set_h_next(0.25);
    let mut y = V1::new(3.0);
    let calls = Cell::new(0);
    let st = s
        .integrate(
            |_, y| {
                calls.set(calls.get() + 1);
                -y
            },
            2.0,
            2.0,
            &mut y,
        )
        .unwrap();
    assert_eq!(st, Stats::default());
    assert_eq!(calls.get(), 0);
    assert_eq!(y[0], 3.0);
    assert_eq!(s.h_next(), 0.25);
}

fn decay_error(tol: f64) -> (f64, Stats) {
    let mut s = DormandPrince::<1>::new(tol, tol);
    let mut y = V1::new(1.0);
    let st = s.integrate(decay, 0.0, 10.0, &mut y).unwrap();
    ((y[0] - (-10.0f64).exp()).abs(), st)
}

fn oscillator_error(tol: f64) -> (f64, Stats) {
    let mut s = DormandPrince::<2>::new(tol, tol);
    let mut y = V2::new(1.0, 0.0);
    let st = s.integrate(oscillator, 0.0, 10.0, &mut y).unwrap();
    let exact = V2::new(10f64.cos(), -10f64.sin());
    ((y - exact).amax(), st)
}

#[test]
fn exponential_decay_and_oscillator_match_the_analytic_solution() {
    for tol in [1e-10, 1e-12] {
        let (e1, s1) = decay_error(tol);
        let (e2, s2) = oscillator_error(tol);
        eprintln!("tol {tol:e}: decay error {e1:e} ({s1:?}), oscillator error {e2:e} ({s2:?})");
        assert!(e1 < 100.0 * tol, "decay error {e1:e} at tol {tol:e}");
        assert!(e2 < 100.0 * tol, "oscillator error {e2:e} at tol {tol:e}");
        // First call: one evaluation at t0, one for the initial step guess, 6 per attempt.
        for s in [s1, s2] {
            assert_eq!(s.evaluations, 2 + 6 * (s.steps + s.rejected));
        }
    }
}

#[test]
fn fixed_steps_converge_with_order_5() {
    // Loose tolerances and h_max force constant steps of h_max.
    let run = |n: usize| {
        let mut s = DormandPrince::<2>::new(1.0, 1.0);
        s.h_max = 10.0 / n as f64;
        s.set_h_next(s.h_max);
        let mut y = V2::new(1.0, 0.0);
        let st = s.integrate(oscillator, 0.0, 10.0, &mut y).unwrap();
        assert_eq!((st.steps, st.rejected), (n, 0));
        (y - V2::new(10f64.cos(), -10f64.sin())).norm()
    };
    let mut prev = run(50);
    for n in [100, 200, 400] {
        let e = run(n);
        let order = (prev / e).log2();
        eprintln!("n = {n}: error {e:e}, observed order {order:.3}");
        assert!((4.7..5.3).contains(&order), "observed order {order}");
        prev = e;
    }
}

#[test]
fn adaptive_error_scales_like_a_5th_order_method() {
    // Halving the tolerance: the error follows the tolerance (ratio about 2) and the work
    // grows by about 2^(1/5); over a wide range the error falls like steps^-5.
    let tols = [1e-5, 5e-6, 1e-7, 5e-8, 1e-9, 5e-10, 1e-11];
    let runs: Vec<(f64, f64)> = tols
        .iter()
        .map(|&tol| {
            let (e, s) = oscillator_error(tol);
            (e, s.steps as f64)
        })
        .collect();
    for (i, (&tol, &(e, n))) in tols.iter().zip(&runs).enumerate() {
        eprintln!("tol {tol:e}: error {e:e}, {n} steps");
        if i % 2 == 1 {
            let (e0, n0) = runs[i - 1];
            let ratio = e0 / e;
            assert!(
                (1.3..3.5).contains(&ratio),
                "error ratio {ratio} on halving tol {tol:e}"
            );
            let work = n / n0;
            assert!((1.0..1.35).contains(&work), "work ratio {work}");
        }
    }
    let (e_first, n_first) = runs[0];
    let (e_last, n_last) = runs[runs.len() - 1];
    let slope = (e_first / e_last).ln() / (n_last / n_first).ln();
    eprintln!("error ~ steps^-{slope:.2}");
    assert!((4.0..6.0).contains(&slope), "error-vs-steps slope {slope}");
}

#[test]
fn many_short_calls_agree_with_one_call() {
    for tol in [1e-10, 1e-12] {
        let mut one = DormandPrince::<2>::new(tol, tol);
        let mut y_one = V2::new(2.0, 0.0);
        let st_one = one.integrate(van_der_pol, 0.0, 10.0, &mut y_one).unwrap();

        let mut many = DormandPrince::<2>::new(tol, tol);
        let mut y_many = V2::new(2.0, 0.0);
        let mut steps = 0;
        for k in 0..1000 {
            let (a, b) = (k as f64 * 0.01, (k + 1) as f64 * 0.01);
            steps += many
                .integrate(van_der_pol, a, b, &mut y_many)
                .unwrap()
                .steps;
        }
        let diff = (y_one - y_many).amax();
        eprintln!(
            "tol {tol:e}: one call {} steps, 1000 calls {steps} steps, difference {diff:e}",
            st_one.steps
        );
        assert!(diff < 1e-9, "difference {diff:e}");
    }
}

#[test]
fn stretch_or_split_instead_of_a_sliver() {
    let run = |t1: f64| {
        let mut s = DormandPrince::<1>::new(1.0, 1.0);
        s.h_max = 1.0;
        s.set_h_next(1.0);
        let mut y = V1::new(1.0);
        let st = s.integrate(|_, y| -0.01 * y, 0.0, t1, &mut y).unwrap();
        assert_eq!(st.rejected, 0);
        (st.steps, s.h_next())
    };
    // 10.02 = 9 steps of 1 and a final step stretched to 1.02.
    assert_eq!(run(10.02), (10, 1.0));
    // 10.5 = 9 steps of 1, then 1.5 split evenly.
    assert_eq!(run(10.5), (11, 1.0));
    // 10.0 exactly.
    assert_eq!(run(10.0), (10, 1.0));
}

#[test]
fn carried_step_is_not_shrunk_by_the_clipped_final_step() {
    let mut s = DormandPrince::<2>::new(1e-9, 1e-9);
    let mut y = V2::new(1.0, 0.0);
    s.integrate(oscillator, 0.0, 10.0, &mut y).unwrap();
    let h = s.h_next();
    assert!(h > 1e-3, "{h}");
    for k in 0..100 {
        let t = 10.0 + k as f64 * 1e-6;
        s.integrate(oscillator, t, t + 1e-6, &mut y).unwrap();
        assert!(s.h_next() >= h, "step {k}: {} < {h}", s.h_next());
    }
}

#[test]
fn h_next_save_and_restore_replays_bit_for_bit() {
    let step = |s: &mut DormandPrince<2>, y: &mut V2, k: usize| {
        let (a, b) = (k as f64 * 0.013, (k + 1) as f64 * 0.013);
        s.integrate(van_der_pol, a, b, y).unwrap();
    };
    let mut s = DormandPrince::<2>::new(1e-8, 1e-10);
    let mut y = V2::new(2.0, 0.0);
    let mut saved = None;
    for k in 0..500 {
        if k == 137 {
            saved = Some((y, s.h_next()));
        }
        step(&mut s, &mut y, k);
    }
    let (y_saved, h_saved) = saved.unwrap();
    // A fresh solver with the same settings, restored from the snapshot.
    let mut r = DormandPrince::<2>::new(1e-8, 1e-10);
    r.set_h_next(h_saved);
    let mut yr = y_saved;
    for k in 137..500 {
        step(&mut r, &mut yr, k);
    }
    assert_eq!(bits(&y), bits(&yr));
    assert_eq!(s.h_next().to_bits(), r.h_next().to_bits());
    // Without restoring h_next the replay differs (so the test has teeth).
    let mut fresh = DormandPrince::<2>::new(1e-8, 1e-10);
    let mut yf = y_saved;
    for k in 137..500 {
        step(&mut fresh, &mut yf, k);
    }
    assert_ne!(bits(&y), bits(&yf));
}

#[test]
fn nan_derivative_is_an_error_and_leaves_the_state() {
    let mut s = DormandPrince::<2>::new(1e-8, 1e-8);
    s.set_h_next(0.01);
    let mut y = V2::new(1.0, 0.0);
    let y0 = y;
    let err = s
        .integrate(
            |t, y| {
                if t > 0.5 {
                    V2::new(f64::NAN, 0.0)
                } else {
                    oscillator(t, y)
                }
            },
            0.0,
            1.0,
            &mut y,
        )
        .unwrap_err();
    match err {
        SolverError::NonFiniteDerivative { t } => assert!((0.49..=0.5).contains(&t), "{t}"),
        e => panic!("{e:?}"),
    }
    assert!(err.to_string().contains("not finite"), "{err}");
    assert_eq!(bits(&y), bits(&y0));
    assert_eq!(s.h_next(), 0.01);

    // Not finite at the start, infinite derivative, non-finite state.
    let mut y = V2::new(1.0, 0.0);
    let e = s.integrate(|_, _| V2::new(f64::INFINITY, 0.0), 3.0, 4.0, &mut y);
    assert_eq!(e, Err(SolverError::NonFiniteDerivative { t: 3.0 }));
    let mut y = V2::new(f64::NAN, 0.0);
    let e = s.integrate(oscillator, 3.0, 4.0, &mut y);
    assert_eq!(e, Err(SolverError::NonFiniteDerivative { t: 3.0 }));
    assert!(y[0].is_nan());
}

#[test]
fn nan_in_a_too_large_step_is_rejected_and_recovers() {
    // f is undefined for y < 0; a huge first step overshoots into it.
    let f = |_t: f64, y: &V1| {
        if y[0] < 0.0 {
            V1::new(f64::NAN)
        } else {
            V1::new(-y[0].sqrt())
        }
    };
    let mut s = DormandPrince::<1>::new(1e-10, 1e-10);
    s.set_h_next(50.0);
    let mut y = V1::new(1.0);
    let st = s.integrate(f, 0.0, 1.0, &mut y).unwrap();
    assert!(st.rejected >= 1, "{st:?}");
    // y = (1 - t/2)^2
    assert!((y[0] - 0.25).abs() < 1e-8, "{}", y[0]);
}

#[test]
fn too_few_steps_is_an_error_and_leaves_the_state() {
    let mut s = DormandPrince::<2>::new(1e-12, 1e-12);
    s.max_steps = 5;
    let mut y = V2::new(1.0, 0.0);
    let e = s.integrate(oscillator, 0.0, 10.0, &mut y).unwrap_err();
    match e {
        SolverError::TooManySteps { t } => assert!(t > 0.0 && t < 10.0, "{t}"),
        e => panic!("{e:?}"),
    }
    assert!(e.to_string().starts_with("too many steps"), "{e}");
    assert_eq!(y, V2::new(1.0, 0.0));
    assert_eq!(s.h_next(), 0.0);
}

#[test]
fn blow_up_gives_step_size_too_small() {
    // y' = y^2, y(0) = 1: y = 1/(1 - t) blows up at t = 1.
    let f = |_t: f64, y: &V1| V1::new(y[0] * y[0]);
    for h_min in [0.0, 1e-6] {
        let mut s = DormandPrince::<1>::new(1e-8, 1e-8);
        s.h_min = h_min;
        let mut y = V1::new(1.0);
        let e = s.integrate(f, 0.0, 2.0, &mut y).unwrap_err();
        match e {
            SolverError::StepSizeTooSmall { t, h } => {
                // The numerical pole lies within the accumulated error of t = 1.
                assert!(t > 0.999 && t < 1.0 + 1e-6, "{t}");
                assert!(h < h_min.max(1e-12), "{h}");
            }
            e => panic!("{e:?}"),
        }
        assert!(e.to_string().contains("step size too small"), "{e}");
        assert_eq!(y[0], 1.0);
    }
}

#[test]
fn invalid_intervals_and_tolerances() {
    let mut s = DormandPrince::<1>::new(1e-8, 1e-8);
    let mut y = V1::new(1.0);
    for (a, b) in [
        (1.0, 0.0),
        (f64::NAN, 1.0),
        (0.0, f64::NAN),
        (0.0, f64::INFINITY),
        (f64::NEG_INFINITY, 0.0),
    ] {
        assert_eq!(
            s.integrate(decay, a, b, &mut y),
            Err(SolverError::InvalidInterval)
        );
    }
    for (rtol, atol) in [
        (-1.0, 1e-8),
        (1e-8, 0.0),
        (f64::NAN, 1e-8),
        (1e-8, f64::INFINITY),
    ] {
        let mut s = DormandPrince::<1>::new(rtol, atol);
        assert_eq!(
            s.integrate(decay, 0.0, 1.0, &mut y),
            Err(SolverError::InvalidTolerance)
        );
    }
    assert_eq!(y[0], 1.0);
    // Pure absolute tolerance is fine.
    let mut s = DormandPrince::<1>::new(0.0, 1e-10);
    s.integrate(decay, 0.0, 1.0, &mut y).unwrap();
    assert!((y[0] - (-1.0f64).exp()).abs() < 1e-8);
    assert!(
        SolverError::InvalidInterval
            .to_string()
            .contains("interval")
    );
}

#[test]
fn set_h_next_sanitizes() {
    let mut s = DormandPrince::<1>::default();
    for bad in [-1.0, f64::NAN, f64::INFINITY, 0.0] {
        s.set_h_next(bad);
        assert_eq!(s.h_next(), 0.0);
    }
    s.set_h_next(1e-3);
    assert_eq!(s.h_next(), 1e-3);
    s.reset();
    assert_eq!(s.h_next(), 0.0);
}
