//! The gain design at initialization: from the design parameters to K.
//!
//! Every failure is a message that names the parameter(s) at fault and why,
//! ready for the FMI logger.

use model_description::declare_enumeration;
use nalgebra::{Complex, DMatrix};
use pendulum::Params;
use state_feedback as sf;

declare_enumeration! {
    /// The design methods, with the values of the `DesignMethod` enumeration.
    pub enum Method;
    pub const DESIGN_METHOD = "DesignMethod", "How the state-feedback gain K is chosen";
    PolePlacement = 1, "pole_placement", "place the closed-loop poles at p1..p4 (Ackermann)";
    Lqr = 2, "lqr", "continuous-time LQR with Q = diag(q1..q4), R = r";
    Dlqr = 3, "dlqr", "discrete-time LQR of the zero-order-hold model sampled at sample_period";
    Manual = 4, "manual", "use manual_K1..manual_K4";
    /// Model predictive control: the DLQR of the prediction period is its unconstrained law.
    Mpc = 5, "mpc", "model predictive control: a QP over horizon steps at every sample, |u| <= u_max, soft |theta1 - theta1_ref| <= theta1_max";
}

/// Everything a design depends on.
#[derive(Clone, Debug, PartialEq)]
pub struct DesignInput {
    pub method: Method,
    pub poles: [Complex<f64>; 4],
    /// Diagonal of Q.
    pub q: [f64; 4],
    pub r: f64,
    pub sample_period: f64,
    pub plant: Params,
    pub manual_k: [f64; 4],
    /// design = mpc: controller samples per prediction step (the prediction period is
    /// `mpc_block * sample_period`).
    pub mpc_block: i32,
}

impl DesignInput {
    /// The period of the sampled model the gain is designed on: the sample period, or for
    /// MPC the prediction period.
    pub fn model_period(&self) -> Result<f64, String> {
        if self.method != Method::Mpc {
            return Ok(self.sample_period);
        }
        if self.mpc_block < 1 {
            return Err(format!(
                "parameter mpc_block = {} is invalid: the prediction step is a whole number \
                 >= 1 of sample periods",
                self.mpc_block
            ));
        }
        Ok(self.sample_period * f64::from(self.mpc_block))
    }
}

/// The result: the gain in use and what it does.
#[derive(Clone, Debug, PartialEq)]
pub struct Design {
    pub k: [f64; 4],
    /// Closed-loop poles in the s-plane, sorted by real part then imaginary part
    /// (for `dlqr`, `s = ln(z) / Ts` of the sampled loop's eigenvalues).
    pub closed_loop_poles: [Complex<f64>; 4],
    pub controllability_rank: usize,
    pub controllability_condition: f64,
    /// Why the design deserves a second look although it succeeded (for fmi2Warning).
    pub warnings: Vec<String>,
}

/// Relative error of a reported closed-loop pole above which the design warns.
const POLE_ACCURACY_WARNING: f64 = 1e-6;

fn sorted(mut poles: Vec<Complex<f64>>) -> Vec<Complex<f64>> {
    poles.sort_by(|a, b| a.re.total_cmp(&b.re).then(a.im.total_cmp(&b.im)));
    poles
}

fn to_array(poles: Vec<Complex<f64>>) -> Result<[Complex<f64>; 4], String> {
    poles
        .try_into()
        .map_err(|_| "the closed loop does not have 4 poles".to_string())
}

/// Computes the gain of `input.method`.
pub fn design(input: &DesignInput) -> Result<Design, String> {
    input.plant.validate().map_err(|e| e.to_string())?;
    let ts = input.sample_period;
    if !(ts.is_finite() && ts > 0.0) {
        return Err(format!(
            "parameter sample_period = {} is invalid: must be positive",
            g(ts)
        ));
    }
    let linearization_is_finite = |p: &Params| {
        let (a4, b4) = p.linearize_upright();
        a4.iter().chain(b4.iter()).all(|v| v.is_finite())
    };
    if !linearization_is_finite(&input.plant) {
        return Err(format!(
            "{} the linearized plant A, B not finite (the values overflow); choose values \
             of a physically meaningful size",
            culprits(&input.plant, |p| linearization_is_finite(p))
        ));
    }
    let (a, b) = linear_model(&input.plant);
    // A finite A and B can still overflow in A^3 B: name the parameters, not the matrix.
    let finite_controllability = |p: &Params| {
        let (a, b) = linear_model(p);
        sf::controllability_matrix(&a, &b)
            .ok()
            .filter(|c| c.iter().all(|v| v.is_finite()))
    };
    let Some(ctrb) = finite_controllability(&input.plant) else {
        return Err(format!(
            "{} the controllability matrix [B AB A^2B A^3B] of the linearized plant not finite \
             (the values overflow); choose values of a physically meaningful size",
            culprits(&input.plant, |p| finite_controllability(p).is_some())
        ));
    };
    let rank = sf::rank(&ctrb, None).map_err(|e| e.to_string())?;
    let condition = sf::condition_number(&ctrb).map_err(|e| e.to_string())?;
    let controllable = |p: &Params| {
        finite_controllability(p).is_some_and(|c| sf::rank(&c, None).is_ok_and(|r| r == 4))
    };
    let uncontrollable = |e: sf::DesignError| match e {
        sf::DesignError::NotControllable { .. } => format!(
            "{e}: {} the linearized plant impossible to steer with u",
            culprits(&input.plant, |p| controllable(p))
        ),
        other => other.to_string(),
    };

    let q = DMatrix::from_diagonal(&nalgebra::DVector::from_column_slice(&input.q));
    let r = DMatrix::from_element(1, 1, input.r);
    let check_weights = || -> Result<(), String> {
        for (i, qi) in input.q.iter().enumerate() {
            if qi.is_nan() || *qi < 0.0 {
                return Err(format!(
                    "parameter q{} = {} is invalid: Q = diag(q1, q2, q3, q4) must be \
                     symmetric positive semi-definite, so every q must be >= 0",
                    i + 1,
                    g(*qi)
                ));
            }
        }
        if input.r.is_nan() || input.r <= 0.0 {
            return Err(format!(
                "parameter r = {} is invalid: R must be positive",
                g(input.r)
            ));
        }
        if rank < 4 {
            return Err(uncontrollable(sf::DesignError::NotControllable {
                rank,
                n: 4,
            }));
        }
        Ok(())
    };
    let weights = format!("q1..q4 = {}, r = {}", g_list(&input.q), g(input.r));
    let lqr_failure = |e: sf::DesignError| lqr_message(&e, input, &weights);
    // The period of the sampled model (for MPC the prediction period, checked below).
    let tp = input.model_period().unwrap_or(ts);
    let period = if input.method == Method::Mpc && input.mpc_block > 1 {
        format!(
            "parameters sample_period = {} and mpc_block = {} (prediction period {})",
            g(ts),
            input.mpc_block,
            g(tp)
        )
    } else {
        format!("parameter sample_period = {}", g(ts))
    };
    let dlqr_failure = |e: sf::DesignError| match e {
        // The continuous plant is controllable (checked above): the sampling lost it.
        sf::DesignError::NotStabilizable { .. } => {
            // A plant parameter whose nominal value alone makes the sampled design solvable is
            // the cause (J1 = 1e300: the arm does not move at any period), not the period.
            let found = suspects(&input.plant, |p| dlqr_solvable(p, tp, &q, &r));
            if found.is_empty() {
                format!(
                    "DLQR design with {weights}: {period} makes the sampled plant (Ad, Bd) lose \
                     the controllability of the continuous one ({e}); {}",
                    if tp < 1e-6 {
                        "the period is so short that Ad = exp(A Ts) rounds to I: choose a longer one"
                    } else {
                        "the period is too long for the plant's fastest mode: choose a shorter one"
                    }
                )
            } else {
                format!(
                    "DLQR design with {weights}: {} the sampled plant (Ad, Bd) at period {} \
                     impossible to stabilize with u ({e}); choose values of a physically \
                     meaningful size",
                    blame(&found),
                    g(tp)
                )
            }
        }
        other => lqr_message(&other, input, &weights),
    };

    let k: [f64; 4] = match input.method {
        Method::PolePlacement => {
            let k = sf::place(&a, &b, &input.poles).map_err(|e| match e {
                sf::DesignError::NotControllable { .. } => uncontrollable(e),
                other => format!("pole placement with poles p1..p4 (p*_re, p*_im): {other}"),
            })?;
            [k[(0, 0)], k[(0, 1)], k[(0, 2)], k[(0, 3)]]
        }
        Method::Lqr => {
            check_weights()?;
            let s = sf::care(&a, &b, &q, &r).map_err(lqr_failure)?;
            [s.k[(0, 0)], s.k[(0, 1)], s.k[(0, 2)], s.k[(0, 3)]]
        }
        Method::Dlqr | Method::Mpc => {
            check_weights()?;
            let tp = input.model_period()?;
            let (ad, bd) = sf::c2d_zoh(&a, &b, tp).map_err(|e| format!("{period}: {e}"))?;
            let s = sf::dare(&ad, &bd, &q, &r).map_err(dlqr_failure)?;
            [s.k[(0, 0)], s.k[(0, 1)], s.k[(0, 2)], s.k[(0, 3)]]
        }
        Method::Manual => input.manual_k,
    };
    if k.iter().any(|x| !x.is_finite()) {
        return Err(format!("the design gave a non-finite gain K = {k:?}"));
    }
    let (poles, worst_error) = closed_loop(&a, &b, &k, input.method, ts)?;
    let mut warnings = Vec::new();
    if input.method == Method::PolePlacement && input.poles.iter().any(|p| p.re >= 0.0) {
        let unstable: Vec<String> = (1..=4)
            .zip(&input.poles)
            .filter(|(_, p)| p.re >= 0.0)
            .map(|(i, p)| {
                let sign = if p.im < 0.0 { "-" } else { "+" };
                format!("p{i} = {}{sign}{}j", g(p.re), g(p.im.abs()))
            })
            .collect();
        warnings.push(format!(
            "the requested closed-loop poles {} are not in the open left half plane: the loop \
             this gain makes is not asymptotically stable",
            unstable.join(", ")
        ));
    }
    if worst_error > POLE_ACCURACY_WARNING {
        warnings.push(format!(
            "the closed-loop poles cl_re_*, cl_im_* are determined only to a relative error of \
             about {}: the loop A - B K with K = {} is so ill-conditioned that rounding the \
             plant's linearization or K to double precision moves its poles that much",
            g(worst_error),
            g_list(&k)
        ));
    }
    Ok(Design {
        k,
        closed_loop_poles: to_array(sorted(poles))?,
        controllability_rank: rank,
        controllability_condition: condition,
        warnings,
    })
}

/// The closed-loop poles of the loop the controller runs (continuous `A - B K`, or the
/// sampled `Ad - Bd K` mapped to the s-plane for dlqr) and how far they move, relative to
/// their size, under a rounding of the data.
fn closed_loop(
    a: &DMatrix<f64>,
    b: &DMatrix<f64>,
    k: &[f64; 4],
    method: Method,
    ts: f64,
) -> Result<(Vec<Complex<f64>>, f64), String> {
    let k = DMatrix::from_row_slice(1, 4, k);
    if !matches!(method, Method::Dlqr | Method::Mpc) {
        let s = sf::closed_loop_spectrum(a, b, &k).map_err(|e| e.to_string())?;
        let worst = s.worst_relative_sensitivity();
        return Ok((s.poles, worst));
    }
    let (ad, bd) = sf::c2d_zoh(a, b, ts).map_err(|e| e.to_string())?;
    let z = sf::closed_loop_spectrum(&ad, &bd, &k).map_err(|e| e.to_string())?;
    let mut worst: f64 = 0.0;
    let poles = z
        .poles
        .iter()
        .zip(&z.sensitivities)
        .map(|(&zi, &dz)| {
            let s = sf::z_to_s(zi, ts);
            // ds = dz / (z ts)
            let ds = dz / (zi.norm() * ts);
            worst = worst.max(if s.norm() > 0.0 { ds / s.norm() } else { ds });
            s
        })
        .collect();
    Ok((poles, worst))
}

/// The message of a failed LQR design: the weights, and for a mode that looks unweighted
/// although every q is positive, that the weights span too many orders of magnitude.
fn lqr_message(e: &sf::DesignError, input: &DesignInput, weights: &str) -> String {
    let method = if input.method == Method::Dlqr {
        "DLQR"
    } else {
        "LQR"
    };
    // The largest and the smallest weight, with their names (q1..q4).
    let named = |i: usize| (format!("q{}", i + 1), input.q[i]);
    let by_size = |a: &(String, f64), b: &(String, f64)| a.1.total_cmp(&b.1);
    let max = (0..input.q.len()).map(named).max_by(by_size);
    let min = (0..input.q.len()).map(named).min_by(by_size);
    if let (Some((max_name, max)), Some((min_name, min))) = (max, min)
        && matches!(e, sf::DesignError::NotDetectable { .. })
        && min > 0.0
    {
        return format!(
            "{method} design with {weights}: every q is positive, so (A, Q) is detectable, but \
             the weights span a factor {} ({max_name} = {} beside {min_name} = {}): beside the \
             largest, the smallest are zero in double precision and a mode looks unweighted \
             ({e}); keep the weights within about 1e12 of each other",
            g(max / min),
            g(max),
            g(min)
        );
    }
    format!("{method} design with {weights}: {e}")
}

/// The linearization at upright rest as the design functions take it.
fn linear_model(p: &Params) -> (DMatrix<f64>, DMatrix<f64>) {
    let (a4, b4) = p.linearize_upright();
    (
        DMatrix::from_column_slice(4, 4, a4.as_slice()),
        DMatrix::from_column_slice(4, 1, b4.as_slice()),
    )
}

/// Whether the discrete LQR of the plant `p` sampled at `ts` has a stabilizing solution.
fn dlqr_solvable(p: &Params, ts: f64, q: &DMatrix<f64>, r: &DMatrix<f64>) -> bool {
    let (a, b) = linear_model(p);
    sf::c2d_zoh(&a, &b, ts).is_ok_and(|(ad, bd)| sf::dare(&ad, &bd, q, r).is_ok())
}

/// "parameter X = v" (or "parameters X = v or Y = w") for the plant parameters whose
/// nominal value alone makes `fine` true, as the cause of what `fine` tests; or all plant
/// parameters if no single one does.
fn culprits(plant: &Params, fine: impl Fn(&Params) -> bool) -> String {
    blame(&suspects(plant, fine))
}

/// "X = v" of each plant parameter whose nominal value alone makes `fine` true.
fn suspects(plant: &Params, fine: impl Fn(&Params) -> bool) -> Vec<String> {
    let nominal = Params::PAPER.to_array();
    let given = plant.to_array();
    let mut found = Vec::new();
    for (i, name) in Params::NAMES.into_iter().enumerate() {
        let mut trial = given;
        trial[i] = nominal[i];
        if given[i] != nominal[i] && fine(&Params::from_array(trial)) {
            found.push(format!("{name} = {}", g(given[i])));
        }
    }
    found
}

/// The subject of a message: the suspects, or all plant parameters if there is none.
fn blame(found: &[String]) -> String {
    match found.len() {
        0 => "the combination of the plant parameters m2 l1 c2 J1 J2 Rm Kb Kt g b1 b2 J2_long \
              J2_cross makes"
            .to_string(),
        1 => format!("parameter {} makes", found[0]),
        _ => format!("parameters {} make", found.join(" or ")),
    }
}

/// A number in C's `%g` form (6 significant digits).
pub fn g(x: f64) -> String {
    sf::format_g(x)
}

pub fn g_list(values: &[f64]) -> String {
    let items: Vec<String> = values.iter().map(|v| g(*v)).collect();
    format!("[{}]", items.join(", "))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn paper(method: Method, q: [f64; 4]) -> DesignInput {
        DesignInput {
            method,
            poles: [
                Complex::new(-2.0, 1.0),
                Complex::new(-2.0, -1.0),
                Complex::new(-5.0, 3.0),
                Complex::new(-5.0, -3.0),
            ],
            q,
            r: 1.0,
            sample_period: 1e-3,
            plant: Params::PAPER,
            manual_k: [0.0; 4],
            mpc_block: 1,
        }
    }

    fn close(k: [f64; 4], expected: [f64; 4], rel: f64) {
        for (a, b) in k.iter().zip(expected) {
            assert!((a - b).abs() <= rel * b.abs(), "{k:?} vs {expected:?}");
        }
    }

    #[test]
    fn the_four_designs_of_the_model_document() {
        let fsf = design(&paper(Method::PolePlacement, [1.0; 4])).unwrap();
        close(fsf.k, [-1.12257, -56.5686, -1.24648, -7.09527], 5e-6);
        let lqr = design(&paper(Method::Lqr, [100.0, 20.0, 10.0, 1.0])).unwrap();
        close(lqr.k, [-10.0, -138.961, -6.92948, -18.9065], 5e-6);
        let dlqr = design(&paper(Method::Dlqr, [100.0, 20.0, 10.0, 1.0])).unwrap();
        close(dlqr.k, [-9.8671, -137.635, -6.84259, -18.7242], 5e-6);
        let poles = dlqr.closed_loop_poles;
        assert!((poles[0].re - -10.5843).abs() < 1e-4);
        assert!((poles[3].re - -3.5222).abs() < 1e-4);
        assert_eq!(fsf.controllability_rank, 4);
    }

    #[test]
    fn poles_outside_the_left_half_plane_are_a_warning() {
        let mut input = paper(Method::PolePlacement, [1.0; 4]);
        input.poles[0] = Complex::new(1.0, 1.0);
        input.poles[1] = Complex::new(1.0, -1.0);
        let d = design(&input).unwrap();
        assert!(d.closed_loop_poles.iter().any(|p| p.re > 0.5));
        let text = d.warnings.join(" ");
        assert!(
            text.contains("p1 = 1+1j, p2 = 1-1j are not in the open left half plane"),
            "{text}"
        );
        assert!(
            design(&paper(Method::PolePlacement, [1.0; 4]))
                .unwrap()
                .warnings
                .is_empty()
        );
    }

    #[test]
    fn errors_name_the_parameter() {
        let mut input = paper(Method::Dlqr, [1.0; 4]);
        input.r = 0.0;
        assert!(design(&input).unwrap_err().contains("parameter r = 0"));
        input.r = 1.0;
        input.q[2] = -1.0;
        assert!(design(&input).unwrap_err().contains("parameter q3 = -1"));
        input.q[2] = 1.0;
        input.sample_period = 0.0;
        assert!(design(&input).unwrap_err().contains("sample_period"));
        input.sample_period = 1e-3;
        input.plant.kt = 0.0;
        assert!(design(&input).unwrap_err().contains("not controllable"));
        let mut input = paper(Method::PolePlacement, [1.0; 4]);
        input.poles[1] = Complex::new(-2.0, 0.5);
        assert!(design(&input).unwrap_err().contains("conjugat"));
    }

    /// The culprit search names each parameter whose nominal value alone makes the test
    /// pass, in field order, with its value as given; none such names them all.
    #[test]
    fn culprits_are_the_parameters_whose_nominal_value_alone_fixes_it() {
        let mut plant = Params::PAPER;
        (plant.kt, plant.m2, plant.b1) = (0.0, 1e300, 0.5);
        // m2 and b1 differ from the paper's values too, but alone fix nothing.
        let kt_fixes = |p: &Params| p.kt > 0.0;
        assert_eq!(culprits(&plant, kt_fixes), "parameter Kt = 0 makes");
        let either_fixes = |p: &Params| p.kt > 0.0 || p.m2 < 1.0;
        assert_eq!(
            culprits(&plant, either_fixes),
            "parameters m2 = 1e+300 or Kt = 0 make"
        );
        let both_needed = |p: &Params| p.kt > 0.0 && p.m2 < 1.0;
        assert!(
            culprits(&plant, both_needed).starts_with("the combination of the plant parameters")
        );
    }
}
