//! The rotary pendulum of docs/model.md sections 4 and 5: the linearized model built from the Table 2
//! parameters must reproduce the gains and poles of docs/model.md section 5 to the digits printed there.

use nalgebra::{Complex, DMatrix, DVector};
use state_feedback::{c2d_zoh, care, closed_loop_poles, dare, place, z_to_s};

mod common;
use common::pendulum;

fn diag(v: &[f64]) -> DMatrix<f64> {
    DMatrix::from_diagonal(&DVector::from_column_slice(v))
}

fn r1() -> DMatrix<f64> {
    DMatrix::from_element(1, 1, 1.0)
}

/// Checks `actual` against a number as printed in docs/model.md: within half a unit of its last
/// printed digit. Returns the relative error, for the summary.
fn assert_printed(actual: f64, printed: &str) -> f64 {
    let value: f64 = printed.parse().unwrap();
    let decimals = printed.split_once('.').map_or(0, |(_, d)| d.len());
    let half_ulp = 0.5 * 10f64.powi(-(decimals as i32));
    assert!(
        (actual - value).abs() <= half_ulp * (1.0 + 1e-9),
        "{actual} does not round to the printed {printed}"
    );
    (actual - value).abs() / value.abs()
}

fn assert_gains(k: &DMatrix<f64>, printed: [&str; 4]) -> f64 {
    assert_eq!(k.shape(), (1, 4));
    (0..4)
        .map(|i| assert_printed(k[(0, i)], printed[i]))
        .fold(0.0, f64::max)
}

const Q_SETS: [[f64; 4]; 3] = [
    [1.0, 1.0, 1.0, 1.0],
    [15.0, 1.0, 1.0, 1.0],
    [100.0, 20.0, 10.0, 1.0],
];

#[test]
fn model_matches_spec_section_4() {
    let (a, b) = pendulum();
    for ((i, j), printed) in [
        ((2, 1), "-5.979661"),
        ((2, 2), "-0.0526713"),
        ((3, 1), "57.626008"),
        ((3, 2), "0.0451473"),
    ] {
        assert_printed(a[(i, j)], printed);
    }
    assert_printed(b[2], "2.884517");
    assert_printed(b[3], "-2.472468");
    let zero = DMatrix::zeros(1, 4);
    let ev = closed_loop_poles(&a, &b, &zero).unwrap();
    assert!(ev.iter().all(|e| e.im == 0.0));
    assert_printed(ev[0].re, "-7.59354");
    // docs/model.md prints -0.0479863; the exact value is -0.04798631 (the cubic
    // s^3 - A33 s^2 - A42 s + A42 A33 - A32 A43 agrees).
    assert_printed(ev[1].re, "-0.0479863");
    assert!(ev[2].re.abs() < 1e-12);
    assert_printed(ev[3].re, "7.58885");
}

#[test]
fn pole_placement_gain() {
    let (a, b) = pendulum();
    let poles = [
        Complex::new(-2.0, 1.0),
        Complex::new(-2.0, -1.0),
        Complex::new(-5.0, 3.0),
        Complex::new(-5.0, -3.0),
    ];
    let k = place(&a, &b, &poles).unwrap();
    let err = assert_gains(&k, ["-1.12257", "-56.5686", "-1.24648", "-7.09527"]);
    println!(
        "place: K = {:.9?}, max relative error vs docs/model.md {err:.2e}",
        k.as_slice()
    );
    let cl = closed_loop_poles(&a, &b, &k).unwrap();
    let expected = [poles[3], poles[2], poles[1], poles[0]];
    for (c, p) in cl.iter().zip(expected) {
        assert!((c - p).norm() < 1e-10 * p.norm(), "{c} vs {p}");
    }
}

#[test]
fn continuous_lqr_gains() {
    let (a, b) = pendulum();
    let printed = [
        ["-1", "-70.687", "-1.61433", "-9.51694"],
        ["-3.87298", "-87.9743", "-3.04786", "-11.8933"],
        ["-10", "-138.961", "-6.92948", "-18.9065"],
    ];
    let mut worst: f64 = 0.0;
    for (qd, printed) in Q_SETS.iter().zip(printed) {
        let q = diag(qd);
        let sol = care(&a, &b, &q, &r1()).unwrap();
        worst = worst.max(assert_gains(&sol.k, printed));
        // With this A the first gain is exactly -sqrt(q11 / r).
        let k0 = -qd[0].sqrt();
        assert!(
            (sol.k[(0, 0)] - k0).abs() <= 1e-12 * k0.abs(),
            "K[0] = {} vs {k0}",
            sol.k[(0, 0)]
        );
        assert!(sol.residual < 1e-12, "residual {}", sol.residual);
        assert!(sol.closed_loop_eigenvalues.iter().all(|e| e.re < 0.0));
        println!(
            "care {qd:?}: K = {:.9?}, residual {:.2e}",
            sol.k.as_slice(),
            sol.residual
        );
    }
    println!("care: max relative error vs docs/model.md {worst:.2e}");
}

#[test]
fn discrete_lqr_gains_and_poles() {
    let (a, b) = pendulum();
    let ts = 0.001;
    let (ad, bd) = c2d_zoh(&a, &b, ts).unwrap();
    let printed = [
        ["-0.990608", "-70.2911", "-1.59983", "-9.46272"],
        ["-3.83327", "-87.4039", "-3.01871", "-11.8151"],
        ["-9.8671", "-137.635", "-6.84259", "-18.7242"],
    ];
    let mut worst: f64 = 0.0;
    let mut last = None;
    for (qd, printed) in Q_SETS.iter().zip(printed) {
        let sol = dare(&ad, &bd, &diag(qd), &r1()).unwrap();
        worst = worst.max(assert_gains(&sol.k, printed));
        assert!(sol.residual < 1e-12, "residual {}", sol.residual);
        println!(
            "dare {qd:?}: K = {:.9?}, residual {:.2e}",
            sol.k.as_slice(),
            sol.residual
        );
        last = Some(sol);
    }
    println!("dare: max relative error vs docs/model.md {worst:.2e}");

    // Q3 closed-loop poles mapped back to the s-plane: -10.5843, -6.35182 +- 0.52556j, -3.5222.
    let sol = last.unwrap();
    let s: Vec<Complex<f64>> = sol
        .closed_loop_eigenvalues
        .iter()
        .map(|&z| z_to_s(z, ts))
        .collect();
    assert_eq!(s.len(), 4);
    let mut by_real = s.clone();
    by_real.sort_by(|x, y| x.re.total_cmp(&y.re).then(x.im.total_cmp(&y.im)));
    assert_printed(by_real[0].re, "-10.5843");
    assert!(by_real[0].im.abs() < 1e-9);
    assert_printed(by_real[1].re, "-6.35182");
    assert_printed(by_real[1].im, "-0.52556");
    assert_printed(by_real[2].re, "-6.35182");
    assert_printed(by_real[2].im, "0.52556");
    assert_printed(by_real[3].re, "-3.5222");
    assert!(by_real[3].im.abs() < 1e-9);
}
