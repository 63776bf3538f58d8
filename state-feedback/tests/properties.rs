//! Properties that hold for any system: Riccati residuals (recomputed here, independently of
//! the crate's own `residual`), requested poles, scalar closed forms.

use nalgebra::{Complex, DMatrix};
use state_feedback::{
    c2d_zoh, care, closed_loop_poles, condition_number, controllability_matrix, dare, place, rank,
    z_to_s,
};

/// Random systems, from a generator of fixed seed (fastrand), so they are the same on every run.
struct Rng(fastrand::Rng);

impl Rng {
    /// Uniform in [lo, hi).
    fn uniform(&mut self, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * self.0.f64()
    }
    fn matrix(&mut self, rows: usize, cols: usize) -> DMatrix<f64> {
        DMatrix::from_fn(rows, cols, |_, _| self.uniform(-2.0, 2.0))
    }
    /// `M'M + 0.1 I` with M uniform in [-2, 2].
    fn spd(&mut self, n: usize) -> DMatrix<f64> {
        let m = self.matrix(n, n);
        m.transpose() * &m + DMatrix::identity(n, n) * 0.1
    }
}

fn scalar(v: f64) -> DMatrix<f64> {
    DMatrix::from_element(1, 1, v)
}

/// Relative CARE residual, computed from the definition.
///
/// X B is formed first: when X is large and nearly singular along B (weakly controllable
/// systems), `(X G) X` would lose digits to cancellation and measure its own rounding.
fn care_residual(
    a: &DMatrix<f64>,
    b: &DMatrix<f64>,
    q: &DMatrix<f64>,
    r: &DMatrix<f64>,
    x: &DMatrix<f64>,
) -> (f64, f64) {
    let xb = x * b;
    let xgx = &xb * r.clone().try_inverse().unwrap() * xb.transpose();
    let atx = a.transpose() * x;
    let res = &atx + atx.transpose() - &xgx + q;
    let denom = q.norm() + 2.0 * atx.norm() + xgx.norm();
    (res.norm() / denom, denom)
}

/// Relative DARE residual, computed from the definition (B'X formed first, as above).
fn dare_residual(
    a: &DMatrix<f64>,
    b: &DMatrix<f64>,
    q: &DMatrix<f64>,
    r: &DMatrix<f64>,
    x: &DMatrix<f64>,
) -> (f64, f64) {
    let btx = b.transpose() * x;
    let s = r + &btx * b;
    let btxa = &btx * a;
    let atxa = a.transpose() * x * a;
    let corr = btxa.transpose() * s.try_inverse().unwrap() * &btxa;
    let res = &atxa - &corr + q - x;
    let denom = q.norm() + x.norm() + atxa.norm() + corr.norm();
    (res.norm() / denom, denom)
}

fn assert_psd_symmetric(x: &DMatrix<f64>) {
    assert!((x - x.transpose()).amax() <= 1e-14 * x.amax());
    let eig = x.clone().symmetric_eigen().eigenvalues;
    assert!(eig.min() >= -1e-10 * eig.amax(), "X not PSD: {eig}");
}

/// Largest relative distance between two sets of poles, pairing each requested pole with the
/// nearest unused computed one.
fn pole_mismatch(computed: &[Complex<f64>], requested: &[Complex<f64>]) -> f64 {
    assert_eq!(computed.len(), requested.len());
    let mut used = vec![false; computed.len()];
    let mut worst: f64 = 0.0;
    for p in requested {
        let (j, d) = (0..computed.len())
            .filter(|&j| !used[j])
            .map(|j| (j, (computed[j] - p).norm()))
            .min_by(|x, y| x.1.total_cmp(&y.1))
            .unwrap();
        used[j] = true;
        worst = worst.max(d / p.norm());
    }
    worst
}

/// The residual that even the exact solution has once rounded to doubles (entries off by
/// eps/2 relative): `eps ||F|| ||X||` (continuous) or `eps (||F||^2 + 1) ||X||` (discrete)
/// against the same denominator as the residual, F = A - B K. For badly conditioned problems
/// (a weakly controllable unstable mode makes K and F huge) it exceeds 1e-12, and no solver
/// can do better than about this.
fn rounding_floor(f: &DMatrix<f64>, x: &DMatrix<f64>, denom: f64, discrete: bool) -> f64 {
    let eps = f64::EPSILON;
    let amplification = if discrete {
        f.norm_squared() + 1.0
    } else {
        f.norm()
    };
    eps * amplification * x.norm() / denom
}

#[test]
fn random_systems_riccati_residuals() {
    let mut rng = Rng(fastrand::Rng::with_seed(0x5EED_0001));
    let mut worst = [0.0f64; 3];
    let mut at_floor = 0;
    for _ in 0..50 {
        let a = rng.matrix(4, 4);
        let b = rng.matrix(4, 1);
        let co = controllability_matrix(&a, &b).unwrap();
        assert_eq!(rank(&co, None).unwrap(), 4);
        let q = rng.spd(4);
        let r = scalar(rng.uniform(0.1, 3.0));

        let c = care(&a, &b, &q, &r).unwrap();
        let (res_c, den_c) = care_residual(&a, &b, &q, &r, &c.x);
        assert!((res_c - c.residual).abs() <= 0.5 * res_c.max(1e-15));
        assert_psd_symmetric(&c.x);
        assert!(c.closed_loop_eigenvalues.iter().all(|e| e.re < 0.0));
        let k = &b.transpose() * &c.x / r[(0, 0)];
        assert!((&k - &c.k).norm() <= 1e-12 * k.norm());
        let floor_c = rounding_floor(&(&a - &b * &c.k), &c.x, den_c, false);

        // The same matrices read as a discrete system (A is often unstable there).
        let d = dare(&a, &b, &q, &r).unwrap();
        let (res_d, den_d) = dare_residual(&a, &b, &q, &r, &d.x);
        assert_psd_symmetric(&d.x);
        assert!(d.closed_loop_eigenvalues.iter().all(|z| z.norm() < 1.0));
        let floor_d = rounding_floor(&(&a - &b * &d.k), &d.x, den_d, true);

        // And its ZOH discretization at 50 ms.
        let (ad, bd) = c2d_zoh(&a, &b, 0.05).unwrap();
        let z = dare(&ad, &bd, &q, &r).unwrap();
        let (res_z, den_z) = dare_residual(&ad, &bd, &q, &r, &z.x);
        let floor_z = rounding_floor(&(&ad - &bd * &z.k), &z.x, den_z, true);

        for (res, floor, what) in [
            (res_c, floor_c, "care"),
            (res_d, floor_d, "dare"),
            (res_z, floor_z, "dare(zoh)"),
        ] {
            assert!(
                res < 1e-12_f64.max(floor),
                "{what}: residual {res:e}, rounding floor {floor:e}"
            );
            if res >= 1e-12 {
                at_floor += 1;
            }
        }
        for (w, res) in worst.iter_mut().zip([res_c, res_d, res_z]) {
            *w = w.max(res);
        }
    }
    println!(
        "max relative residual: care {:.2e}, dare {:.2e}, dare(zoh) {:.2e}; {at_floor} of 150 \
         above 1e-12 (each below its rounding floor)",
        worst[0], worst[1], worst[2]
    );
}

#[test]
fn random_multi_input_riccati() {
    let mut rng = Rng(fastrand::Rng::with_seed(0x5EED_0002));
    for _ in 0..20 {
        let a = rng.matrix(4, 4);
        let b = rng.matrix(4, 2);
        let q = rng.spd(4);
        let r = rng.spd(2);
        let c = care(&a, &b, &q, &r).unwrap();
        assert!(care_residual(&a, &b, &q, &r, &c.x).0 < 1e-12);
        assert_eq!(c.k.shape(), (2, 4));
        let d = dare(&a, &b, &q, &r).unwrap();
        assert!(dare_residual(&a, &b, &q, &r, &d.x).0 < 1e-12);
    }
}

#[test]
fn random_pole_placement() {
    let mut rng = Rng(fastrand::Rng::with_seed(0x5EED_0003));
    let mut worst: f64 = 0.0;
    let mut max_cond: f64 = 0.0;
    for case in 0..50 {
        let a = rng.matrix(4, 4);
        let b = rng.matrix(4, 1);
        let mut poles = Vec::new();
        let pairs = case % 3; // 0, 1 or 2 conjugate pairs
        for _ in 0..pairs {
            let p = Complex::new(rng.uniform(-6.0, -0.5), rng.uniform(0.2, 4.0));
            poles.push(p);
            poles.push(p.conj());
        }
        while poles.len() < 4 {
            poles.push(Complex::new(rng.uniform(-6.0, -0.5), 0.0));
        }
        let k = place(&a, &b, &poles).unwrap();
        let cl = closed_loop_poles(&a, &b, &k).unwrap();
        let err = pole_mismatch(&cl, &poles);
        assert!(err < 1e-8, "case {case}: poles off by {err:e}");
        worst = worst.max(err);
        max_cond =
            max_cond.max(condition_number(&controllability_matrix(&a, &b).unwrap()).unwrap());
    }
    println!("place: max relative pole error {worst:.2e} (max cond(C) {max_cond:.1e})");
}

#[test]
fn place_on_a_companion_form_gives_the_polynomial_difference() {
    // In controllable companion form K is the difference of the coefficient vectors.
    // x''' + 2 x'' + 3 x' + 4 x = u, poles -1, -2, -3: s^3 + 6 s^2 + 11 s + 6.
    #[rustfmt::skip]
    let a = DMatrix::from_row_slice(3, 3, &[
        0.0, 1.0, 0.0,
        0.0, 0.0, 1.0,
        -4.0, -3.0, -2.0,
    ]);
    let b = DMatrix::from_column_slice(3, 1, &[0.0, 0.0, 1.0]);
    let poles = [-1.0, -2.0, -3.0].map(|re| Complex::new(re, 0.0));
    let k = place(&a, &b, &poles).unwrap();
    let expected = [6.0 - 4.0, 11.0 - 3.0, 6.0 - 2.0];
    for i in 0..3 {
        assert!((k[(0, i)] - expected[i]).abs() < 1e-13, "{k}");
    }
}

#[test]
fn scalar_care_closed_forms() {
    // a = 0, b = 1: k = sqrt(q / r), x = sqrt(q r).
    for (q, r) in [(1.0, 1.0), (4.0, 0.25), (1e-4, 3.0), (50.0, 2.0)] {
        let s = care(&scalar(0.0), &scalar(1.0), &scalar(q), &scalar(r)).unwrap();
        let k: f64 = (q / r).sqrt();
        assert!(
            (s.k[(0, 0)] - k).abs() <= 1e-14 * k,
            "{} vs {k}",
            s.k[(0, 0)]
        );
        assert!((s.x[(0, 0)] - (q * r).sqrt()).abs() <= 1e-14 * (q * r).sqrt());
        assert!((s.closed_loop_eigenvalues[0].re + k).abs() <= 1e-14 * k);
    }
    // General scalar: x = r (a + sqrt(a^2 + b^2 q / r)) / b^2.
    for (a, b, q, r) in [
        (1.0, 1.0, 0.5, 1.0),
        (2.0, 0.5, 3.0, 0.7),
        (-1.5, 2.0, 1.0, 4.0),
    ] {
        let s = care(&scalar(a), &scalar(b), &scalar(q), &scalar(r)).unwrap();
        let x: f64 = r * (a + (a * a + b * b * q / r).sqrt()) / (b * b);
        assert!(
            (s.x[(0, 0)] - x).abs() <= 1e-14 * x.abs().max(1.0),
            "{} vs {x}",
            s.x[(0, 0)]
        );
    }
}

#[test]
fn scalar_dare_closed_form() {
    // x = a^2 x r / (r + b^2 x) + q  <=>  b^2 x^2 + (r (1 - a^2) - q b^2) x - q r = 0.
    for (a, b, q, r) in [
        (0.9, 1.0, 1.0, 1.0),
        (1.5, 0.3, 2.0, 0.5),
        (-2.0, 1.0, 0.5, 3.0),
        (1.2, 1.0, 1e-3, 1.0),
    ] {
        let s = dare(&scalar(a), &scalar(b), &scalar(q), &scalar(r)).unwrap();
        let p: f64 = r * (1.0 - a * a) - q * b * b;
        let x = (-p + (p * p + 4.0 * b * b * q * r).sqrt()) / (2.0 * b * b);
        let k = a * b * x / (r + b * b * x);
        assert!(
            (s.x[(0, 0)] - x).abs() <= 1e-13 * x.abs().max(1.0),
            "{} vs {x}",
            s.x[(0, 0)]
        );
        assert!((s.k[(0, 0)] - k).abs() <= 1e-13 * k.abs().max(1.0));
        assert!((s.closed_loop_eigenvalues[0].re - (a - b * k)).abs() <= 1e-13);
    }
}

#[test]
fn scalar_zoh_closed_form() {
    for (a, b, ts) in [
        (-1.0, 2.0, 0.1),
        (3.0, 0.5, 0.01),
        (-50.0, 1.0, 0.001),
        (0.7, -1.0, 2.0),
    ] {
        let (ad, bd) = c2d_zoh(&scalar(a), &scalar(b), ts).unwrap();
        let e: f64 = (a * ts).exp();
        let bz = (e - 1.0) / a * b;
        assert!((ad[(0, 0)] - e).abs() <= 1e-14 * e, "{} vs {e}", ad[(0, 0)]);
        assert!(
            (bd[(0, 0)] - bz).abs() <= 1e-13 * bz.abs(),
            "{} vs {bz}",
            bd[(0, 0)]
        );
    }
    // a = 0: a pure integrator gives Bd = b ts.
    let (ad, bd) = c2d_zoh(&scalar(0.0), &scalar(3.0), 0.2).unwrap();
    assert_eq!(ad[(0, 0)], 1.0);
    assert!((bd[(0, 0)] - 0.6).abs() < 1e-15);
}

#[test]
fn zoh_matches_the_integral_formula() {
    // For invertible A, Bd = A^-1 (Ad - I) B.
    let mut rng = Rng(fastrand::Rng::with_seed(0x5EED_0004));
    for _ in 0..10 {
        let a = rng.matrix(3, 3);
        let b = rng.matrix(3, 2);
        let ts = 0.3;
        let (ad, bd) = c2d_zoh(&a, &b, ts).unwrap();
        assert!((&ad - (&a * ts).exp()).norm() < 1e-13 * ad.norm());
        let expected = a
            .clone()
            .lu()
            .solve(&((&ad - DMatrix::identity(3, 3)) * &b))
            .unwrap();
        assert!((&bd - &expected).norm() < 1e-12 * expected.norm());
    }
}

#[test]
fn z_to_s_inverts_the_sampling_map() {
    let ts = 0.001;
    for s in [
        Complex::new(-3.5, 0.0),
        Complex::new(-6.0, 0.5),
        Complex::new(2.0, -100.0),
    ] {
        let z = (s * ts).exp();
        assert!((z_to_s(z, ts) - s).norm() < 1e-10 * s.norm());
    }
}

#[test]
fn discrete_lqr_approaches_continuous_as_ts_shrinks() {
    // With Q and R fixed, the ZOH discrete gain tends to the continuous one as ts -> 0.
    let a = DMatrix::from_row_slice(2, 2, &[0.0, 1.0, 2.0, -0.5]);
    let b = DMatrix::from_column_slice(2, 1, &[0.0, 1.0]);
    let q = DMatrix::identity(2, 2);
    let r = scalar(1.0);
    let kc = care(&a, &b, &q, &r).unwrap().k;
    let mut previous = f64::INFINITY;
    for ts in [0.1, 0.01, 0.001] {
        let (ad, bd) = c2d_zoh(&a, &b, ts).unwrap();
        let kd = dare(&ad, &bd, &q, &r).unwrap().k;
        let gap = (&kd - &kc).norm() / kc.norm();
        assert!(gap < previous);
        previous = gap;
    }
    assert!(previous < 2e-3);
}
