//! Solver-independent checks of the pendulum physics against docs/model.md.

use pendulum::{Matrix2, Matrix4, Params, State, Vector4};

/// Random states and parameters, from a generator of fixed seed (fastrand), so every
/// run tests the same cases.
struct Rng(fastrand::Rng);

impl Rng {
    fn uniform(&mut self, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * self.0.f64()
    }
    fn state(&mut self) -> State {
        State::new(
            self.uniform(-7.0, 7.0),
            self.uniform(-7.0, 7.0),
            self.uniform(-15.0, 15.0),
            self.uniform(-15.0, 15.0),
        )
    }
    /// The paper's parameters, each scaled by a random factor in [0.5, 2), with friction.
    fn params(&mut self) -> Params {
        let p = Params::PAPER;
        Params {
            l1: p.l1 * self.uniform(0.5, 2.0),
            j1: p.j1 * self.uniform(0.5, 2.0),
            m2: p.m2 * self.uniform(0.5, 2.0),
            c2: p.c2 * self.uniform(0.5, 2.0),
            j2: p.j2 * self.uniform(0.5, 2.0),
            rm: p.rm * self.uniform(0.5, 2.0),
            kb: p.kb * self.uniform(0.5, 2.0),
            kt: p.kt * self.uniform(0.5, 2.0),
            g: p.g * self.uniform(0.5, 2.0),
            b1: self.uniform(0.0, 2e-3),
            b2: self.uniform(0.0, 2e-4),
            // the complete rigid body: a rod (long ~ 0) to a disc (long ~ 2 J2)
            j2_long: p.j2 * self.uniform(0.0, 2.0),
            j2_cross: p.j2 * self.uniform(0.0, 2.0),
        }
    }
}

fn with_friction() -> Params {
    Params {
        b1: 1.5e-3,
        b2: 2.0e-4,
        ..Params::PAPER
    }
}

/// docs/model.md section 3 written out the plain way (D = M11 M22 - M12^2, general
/// 2x2 solve), independently of the crate's implementation. The rigid body's spin about its
/// long and cross axes is written as the kinetic energy gives it, J2_long cos^2 + J2_cross
/// sin^2, not in the crate's single sin^2 coefficient.
fn spec_derivatives(p: &Params, x: &State, u: f64) -> State {
    let (s, c) = (x[1].sin(), x[1].cos());
    let (w1, w2) = (x[2], x[3]);
    let m11 = p.j1
        + p.m2 * p.l1 * p.l1
        + p.m2 * p.c2 * p.c2 * s * s
        + p.j2_long * c * c
        + p.j2_cross * s * s;
    let m12 = p.m2 * p.l1 * p.c2 * c;
    let m22 = p.j2 + p.m2 * p.c2 * p.c2;
    // 1/2 dM11/dtheta2 = (m2 c2^2 + J2_cross - J2_long) s c
    let half_dm11 = (p.m2 * p.c2 * p.c2 + p.j2_cross) * s * c - p.j2_long * c * s;
    let tau1 = p.kt / p.rm * u - p.kb * p.kt / p.rm * w1;
    let r1 = tau1 - p.b1 * w1 - 2.0 * half_dm11 * w1 * w2 + p.m2 * p.l1 * p.c2 * s * w2 * w2;
    let r2 = half_dm11 * w1 * w1 + p.m2 * p.g * p.c2 * s - p.b2 * w2;
    let m = Matrix2::new(m11, m12, m12, m22);
    let acc = m.lu().solve(&nalgebra::Vector2::new(r1, r2)).unwrap();
    State::new(w1, w2, acc[0], acc[1])
}

/// dM/dtheta2, written from the mass matrix by hand.
fn mass_matrix_dtheta2(p: &Params, theta2: f64) -> Matrix2 {
    let (s, c) = (theta2.sin(), theta2.cos());
    let d11 = 2.0 * (p.m2 * p.c2 * p.c2 + p.j2_cross - p.j2_long) * s * c;
    let d12 = -p.m2 * p.l1 * p.c2 * s;
    Matrix2::new(d11, d12, d12, 0.0)
}

/// dE/dt along the equations, as the exact identity
/// `omega' (M omegadot + 1/2 Mdot omega) + dV/dt`, together with the size of its terms
/// (to judge round-off).
fn energy_rate(p: &Params, x: &State, u: f64) -> (f64, f64) {
    let f = p.derivatives(x, u);
    let m = p.mass_matrix(x[1]);
    let mdot = mass_matrix_dtheta2(p, x[1]) * x[3];
    let w = nalgebra::Vector2::new(x[2], x[3]);
    let wdot = nalgebra::Vector2::new(f[2], f[3]);
    let kin_terms = m * wdot + 0.5 * mdot * w;
    let dv = -p.m2 * p.g * p.c2 * x[1].sin() * x[3];
    let rate = w.dot(&kin_terms) + dv;
    let scale = (w[0] * kin_terms[0]).abs() + (w[1] * kin_terms[1]).abs() + dv.abs();
    (rate, scale)
}

fn central_difference(p: &Params, x: &State, u: f64) -> (Matrix4, Vector4) {
    // Fourth-order central stencil (f(-2h) - 8 f(-h) + 8 f(h) - f(2h)) / 12h.
    let stencil = |g: &dyn Fn(f64) -> State, h: f64| {
        (g(-2.0 * h) - 8.0 * g(-h) + 8.0 * g(h) - g(2.0 * h)) / (12.0 * h)
    };
    let mut a = Matrix4::zeros();
    for j in 0..4 {
        let h = 1e-3;
        let shifted = |d: f64| {
            let mut xs = *x;
            xs[j] += d;
            p.derivatives(&xs, u)
        };
        a.set_column(j, &stencil(&shifted, h));
    }
    let h = 1e-3;
    let b = stencil(&|d: f64| p.derivatives(x, u + d), h);
    (a, b)
}

/// Largest entry-wise deviation, relative to max(|exact entry|, floor).
fn max_rel_dev(exact: &[f64], approx: &[f64], floor: f64) -> f64 {
    exact
        .iter()
        .zip(approx)
        .map(|(e, a)| (e - a).abs() / e.abs().max(floor))
        .fold(0.0, f64::max)
}

#[test]
fn default_is_paper_table_2() {
    let p = Params::default();
    assert_eq!(p, Params::PAPER);
    assert_eq!(p.l1, 0.16);
    assert_eq!(p.j1, 0.00215058);
    assert_eq!(p.m2, 0.022);
    assert_eq!(p.c2, 0.08);
    assert_eq!(p.j2, 0.00018773);
    assert_eq!(p.rm, 2.5604);
    assert_eq!(p.kb, 0.01826);
    assert_eq!(p.kt, 0.01826);
    assert_eq!(p.g, 9.8);
    assert_eq!((p.b1, p.b2), (0.0, 0.0));
    assert_eq!(p.validate(), Ok(()));
}

#[test]
fn derivatives_match_the_spec_formulas() {
    let mut rng = Rng(fastrand::Rng::with_seed(1));
    for i in 0..1000 {
        let p = if i % 2 == 0 {
            Params::PAPER
        } else {
            rng.params()
        };
        let x = rng.state();
        let u = rng.uniform(-12.0, 12.0);
        let f = p.derivatives(&x, u);
        let g = spec_derivatives(&p, &x, u);
        assert_eq!(f[0], x[2]);
        assert_eq!(f[1], x[3]);
        for j in 2..4 {
            let tol = 1e-12 * g[j].abs().max(1.0);
            assert!((f[j] - g[j]).abs() <= tol, "{f} vs {g}");
        }
    }
    // The upright rest is an equilibrium, and so is the hanging one.
    assert_eq!(
        Params::PAPER.derivatives(&State::zeros(), 0.0),
        State::zeros()
    );
    let down = Params::PAPER.derivatives(&State::new(0.3, std::f64::consts::PI, 0.0, 0.0), 0.0);
    assert!(down.norm() < 1e-14, "{down}");
}

#[test]
fn motor_and_energy_helpers() {
    let p = Params::PAPER;
    let i = p.motor_current(2.0, 5.0);
    assert!((i - (5.0 - 0.01826 * 2.0) / 2.5604).abs() < 1e-15);
    assert!((p.motor_torque(2.0, 5.0) - 0.01826 * i).abs() < 1e-17);
    let x = State::new(0.4, 0.7, 1.3, -2.1);
    let m = p.mass_matrix(x[1]);
    assert_eq!(m[(0, 1)], m[(1, 0)]);
    let w = nalgebra::Vector2::new(x[2], x[3]);
    let t = 0.5 * w.dot(&(m * w));
    assert!((p.kinetic_energy(&x) - t).abs() < 1e-16);
    let v = 0.022 * 9.8 * 0.08 * 0.7f64.cos();
    assert!((p.potential_energy(&x) - v).abs() < 1e-17);
    assert!((p.energy(&x) - t - v).abs() < 1e-16);
    // Positive definite mass matrix at every angle.
    for k in 0..64 {
        let m = p.mass_matrix(k as f64 * 0.1);
        assert!(m[(0, 0)] > 0.0 && m.determinant() > 0.0);
    }
}

#[test]
fn energy_is_conserved_without_loss_or_input() {
    let mut rng = Rng(fastrand::Rng::with_seed(2));
    let mut worst = 0.0f64;
    for i in 0..2000 {
        let mut p = if i % 2 == 0 {
            Params::PAPER
        } else {
            rng.params()
        };
        p.kb = 0.0;
        p.b1 = 0.0;
        p.b2 = 0.0;
        let x = rng.state();
        let (rate, scale) = energy_rate(&p, &x, 0.0);
        worst = worst.max(rate.abs() / scale.max(f64::MIN_POSITIVE));
        assert!(
            rate.abs() <= 1e-13 * scale,
            "dE/dt = {rate} (scale {scale}) at {x}"
        );
    }
    eprintln!("energy conservation: worst |dE/dt| / scale = {worst:e}");
}

#[test]
fn energy_balance_with_back_emf_friction_and_input() {
    let mut rng = Rng(fastrand::Rng::with_seed(3));
    for i in 0..2000 {
        let p = if i % 3 == 0 {
            with_friction()
        } else {
            rng.params()
        };
        let x = rng.state();
        let u = rng.uniform(-12.0, 12.0);
        let (rate, scale) = energy_rate(&p, &x, u);
        let (w1, w2) = (x[2], x[3]);
        let tau1 = p.kt * (u - p.kb * w1) / p.rm;
        let expected = tau1 * w1 - p.b1 * w1 * w1 - p.b2 * w2 * w2;
        let tol = 1e-14 * (scale + expected.abs());
        assert!(
            (rate - expected).abs() <= tol,
            "dE/dt = {rate}, expected {expected} at {x}, u = {u}"
        );
    }
}

/// |value - printed| within half a unit of the last printed digit.
fn assert_printed(value: f64, printed: f64, decimals: i32, what: &str) {
    let half_unit = 0.5 * 10f64.powi(-decimals);
    assert!(
        (value - printed).abs() <= half_unit,
        "{what} = {value}, docs/model.md prints {printed}"
    );
}

#[test]
fn linearize_upright_matches_the_spec_table() {
    let (a, b) = Params::PAPER.linearize_upright();
    // docs/model.md counts from 1: A[3,2] is a[(2, 1)].
    assert_printed(a[(2, 1)], -5.979661, 6, "A[3,2]");
    assert_printed(a[(2, 2)], -0.0526713, 7, "A[3,3]");
    assert_printed(a[(3, 1)], 57.626008, 6, "A[4,2]");
    assert_printed(a[(3, 2)], 0.0451473, 7, "A[4,3]");
    assert_printed(b[2], 2.884517, 6, "B[3]");
    assert_printed(b[3], -2.472468, 6, "B[4]");
    let structural = Matrix4::new(
        0.0,
        0.0,
        1.0,
        0.0, //
        0.0,
        0.0,
        0.0,
        1.0, //
        0.0,
        a[(2, 1)],
        a[(2, 2)],
        0.0, //
        0.0,
        a[(3, 1)],
        a[(3, 2)],
        0.0,
    );
    assert_eq!(a, structural);
    assert_eq!((b[0], b[1]), (0.0, 0.0));
}

#[test]
fn open_loop_eigenvalues_match_the_model_document() {
    let (a, _) = Params::PAPER.linearize_upright();
    let mut ev: Vec<f64> = a
        .complex_eigenvalues()
        .iter()
        .map(|z| {
            assert!(z.im.abs() < 1e-12, "complex eigenvalue {z}");
            z.re
        })
        .collect();
    ev.sort_by(f64::total_cmp);
    assert_printed(ev[0], -7.59354, 5, "eigenvalue");
    // docs/model.md section 4 prints -0.0479863 (the exact value is -0.04798631451).
    assert_printed(ev[1], -0.0479863, 7, "eigenvalue");
    assert!(
        (ev[1] - -0.047986314507360).abs() <= 1e-14,
        "eigenvalue {}",
        ev[1]
    );
    assert!(ev[2].abs() < 1e-12, "eigenvalue {} should be 0", ev[2]);
    assert_printed(ev[3], 7.58885, 5, "eigenvalue");
}

#[test]
fn controllability_matrix_has_rank_4() {
    let (a, b) = Params::PAPER.linearize_upright();
    let mut c = Matrix4::zeros();
    let mut col = b;
    for j in 0..4 {
        c.set_column(j, &col);
        col = a * col;
    }
    assert_eq!(c.rank(1e-12 * c.norm()), 4);
    // A dead motor (Kt = 0) is valid physics but uncontrollable.
    let dead = Params {
        kt: 0.0,
        ..Params::PAPER
    };
    assert_eq!(dead.validate(), Ok(()));
    assert_eq!(dead.linearize_upright().1, Vector4::zeros());
}

#[test]
fn linearize_upright_matches_finite_differences() {
    for p in [Params::PAPER, with_friction()] {
        let (a, b) = p.linearize_upright();
        let (fa, fb) = central_difference(&p, &State::zeros(), 0.0);
        assert!(
            max_rel_dev(a.as_slice(), fa.as_slice(), 1.0) < 1e-8,
            "{a} vs {fa}"
        );
        assert!(
            max_rel_dev(b.as_slice(), fb.as_slice(), 1.0) < 1e-8,
            "{b} vs {fb}"
        );
    }
}

#[test]
fn linearize_upright_friction_terms() {
    let p = with_friction();
    let (a, b) = p.linearize_upright();
    let (a0, b0) = Params::PAPER.linearize_upright();
    assert_eq!(b, b0);
    // The friction columns are -M(0)^-1 [b1 0; 0 b2] added to the omega columns.
    let minv = p.mass_matrix(0.0).try_inverse().unwrap();
    for (row, mrow) in [(2usize, 0usize), (3, 1)] {
        let d_w1 = a[(row, 2)] - a0[(row, 2)];
        let d_w2 = a[(row, 3)] - a0[(row, 3)];
        assert!((d_w1 + minv[(mrow, 0)] * p.b1).abs() < 1e-12);
        assert!((d_w2 + minv[(mrow, 1)] * p.b2).abs() < 1e-12);
    }
}

#[test]
fn jacobian_equals_linearize_upright_at_rest() {
    for p in [Params::PAPER, with_friction()] {
        let (a, b) = p.linearize_upright();
        let (ja, jb) = p.jacobian(&State::zeros(), 0.0);
        assert!((a - ja).abs().max() <= 1e-14 * a.abs().max(), "{a} vs {ja}");
        assert!((b - jb).abs().max() <= 1e-14 * b.abs().max(), "{b} vs {jb}");
    }
}

#[test]
fn jacobian_matches_finite_differences_at_random_states() {
    let mut rng = Rng(fastrand::Rng::with_seed(4));
    let mut worst = 0.0f64;
    for i in 0..300 {
        let p = match i % 3 {
            0 => Params::PAPER,
            1 => with_friction(),
            _ => rng.params(),
        };
        let x = rng.state();
        let u = rng.uniform(-12.0, 12.0);
        let (a, b) = p.jacobian(&x, u);
        let (fa, fb) = central_difference(&p, &x, u);
        // Entries far below the size of the largest one in their row are judged against
        // that size (finite differences cannot resolve them more finely).
        for r in 0..4 {
            let row: Vec<f64> = (0..4).map(|j| a[(r, j)]).chain([b[r]]).collect();
            let frow: Vec<f64> = (0..4).map(|j| fa[(r, j)]).chain([fb[r]]).collect();
            let floor = 1e-3 * row.iter().fold(1.0f64, |m, v| m.max(v.abs()));
            let dev = max_rel_dev(&row, &frow, floor);
            worst = worst.max(dev);
            assert!(dev < 1e-6, "row {r}: {row:?} vs {frow:?} at {x}, u = {u}");
        }
        // theta1 never enters.
        assert_eq!(a.column(0).abs().max(), 0.0);
    }
    eprintln!("jacobian vs central differences: worst relative deviation {worst:e}");
}

#[test]
fn validate_names_each_bad_parameter() {
    type Setter = fn(&mut Params, f64);
    let fields: [(&str, Setter, bool); 11] = [
        ("l1", |p, v| p.l1 = v, true),
        ("J1", |p, v| p.j1 = v, true),
        ("m2", |p, v| p.m2 = v, true),
        ("c2", |p, v| p.c2 = v, false),
        ("J2", |p, v| p.j2 = v, true),
        ("Rm", |p, v| p.rm = v, true),
        ("Kb", |p, v| p.kb = v, false),
        ("Kt", |p, v| p.kt = v, false),
        ("g", |p, v| p.g = v, false),
        ("b1", |p, v| p.b1 = v, false),
        ("b2", |p, v| p.b2 = v, false),
    ];
    // The array form ends with the two inertias the paper's model leaves at 0.
    let mut p = Params::PAPER;
    (p.j2_long, p.j2_cross) = (1.5, 2.5);
    assert_eq!(p.to_array()[11..], [1.5, 2.5]);
    assert_eq!(Params::NAMES[11..], ["J2_long", "J2_cross"]);
    assert_eq!(Params::from_array(p.to_array()), p);
    for (i, name) in [(11, "J2_long"), (12, "J2_cross")] {
        let mut values = Params::PAPER.to_array();
        values[i] = -1.0;
        assert_eq!(
            Params::from_array(values).validate().unwrap_err().name,
            name
        );
    }
    for (i, (name, set, strictly_positive)) in fields.into_iter().enumerate() {
        // The array form names and orders the fields as this table does.
        assert_eq!(Params::NAMES[i], name);
        let mut p = Params::PAPER;
        set(&mut p, 1234.5);
        let values = p.to_array();
        assert_eq!(values[i], 1234.5, "{name}");
        assert_eq!(Params::from_array(values), p, "{name}");
        let mut bad = vec![-1.0, f64::NAN, f64::INFINITY, f64::NEG_INFINITY, -1e-300];
        if strictly_positive {
            bad.push(0.0);
            bad.push(-0.0);
        } else {
            let mut p = Params::PAPER;
            set(&mut p, 0.0);
            assert_eq!(p.validate(), Ok(()), "{name} = 0 should be accepted");
        }
        for v in bad {
            let mut p = Params::PAPER;
            set(&mut p, v);
            let e = p.validate().expect_err(name);
            assert_eq!(e.name, name);
            assert!(v.is_nan() && e.value.is_nan() || e.value == v);
            let text = e.to_string();
            assert!(text.starts_with(&format!("parameter {name} = ")), "{text}");
            assert!(text.contains("is invalid: must"), "{text}");
        }
    }
    let refusal = |p: &Params| p.validate().unwrap_err().to_string();
    let mut p = Params::PAPER;
    p.j1 = -1.0;
    assert_eq!(
        refusal(&p),
        "parameter J1 = -1 is invalid: must be positive"
    );
    p.j1 = f64::NAN;
    assert_eq!(
        refusal(&p),
        "parameter J1 = NaN is invalid: must be a number (it is NaN)"
    );
    p = Params::PAPER;
    p.b2 = -0.5;
    assert_eq!(
        refusal(&p),
        "parameter b2 = -0.5 is invalid: must not be negative"
    );
    p.rm = f64::INFINITY;
    // The first offending parameter in field order is reported.
    assert_eq!(refusal(&p), "parameter Rm = inf is invalid: must be finite");
}

/// The energy gradient and the motor partials against central differences of
/// the functions they differentiate.
#[test]
fn energy_and_motor_partials_match_finite_differences() {
    let p = Params::PAPER;
    let x = State::new(0.3, 0.7, -1.1, 2.3);
    let gradient = p.energy_gradient(&x);
    for (i, &analytic) in gradient.iter().enumerate() {
        let h = 1e-6;
        let (mut plus, mut minus) = (x, x);
        plus[i] += h;
        minus[i] -= h;
        let numeric = (p.energy(&plus) - p.energy(&minus)) / (2.0 * h);
        assert!(
            (analytic - numeric).abs() <= 1e-8 * (1.0 + numeric.abs()),
            "dE/dx[{i}]: {analytic} against {numeric}"
        );
    }
    let (omega1, u, h) = (2.0, 5.0, 1e-4);
    let d = |f: &dyn Fn(f64, f64) -> f64| {
        (
            (f(omega1 + h, u) - f(omega1 - h, u)) / (2.0 * h),
            (f(omega1, u + h) - f(omega1, u - h)) / (2.0 * h),
        )
    };
    for (analytic, numeric) in [
        (p.motor_current_partials(), d(&|w, v| p.motor_current(w, v))),
        (p.motor_torque_partials(), d(&|w, v| p.motor_torque(w, v))),
    ] {
        for (a, n) in [(analytic.0, numeric.0), (analytic.1, numeric.1)] {
            assert!((a - n).abs() <= 1e-9 * (1.0 + n.abs()), "{a} against {n}");
        }
    }
}
