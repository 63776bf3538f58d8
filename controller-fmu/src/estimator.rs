//! Output feedback: the state the control law uses, estimated from the two measured
//! angles `y = C x = [theta1, theta2]`, and integral action on the arm angle.
//!
//! All estimators run at the sample instants `k` (period `Ts`) on the zero-order-hold
//! model `x[k+1] = Ad x[k] + Bd u[k]` of the design model.
//!
//! - `derivative_filter`: the angles as measured, the velocities by the filtered
//!   differentiator `wc s / (s + wc)` with its pole matched, `a = exp(-wc Ts)`:
//!   `omega[k] = a omega[k-1] + (1 - a) (theta[k] - theta[k-1]) / Ts` (unit gain on ramps);
//! - `observer`, `kalman`: the current-form estimator
//!   `x_bar[k] = x_pred[k] + Lc (y[k] - C x_pred[k])`, `x_pred[k+1] = Ad x_bar[k] + Bd u[k]`,
//!   whose prediction error obeys `e[k+1] = (Ad - Lp C) e[k]` with the predictor gain
//!   `Lp = Ad Lc` (shown as the calculated parameters `L_i_j`). `observer` places the
//!   eigenvalues of `Ad - Lp C` at `exp(observer_speed s_i Ts)`, `s_i` the controller's
//!   closed-loop poles, by Ackermann's formula on the dual pair `(F', C' g)`,
//!   `F = (Ad - I) / Ts` (the same eigenvalue problem shifted and scaled, far better
//!   conditioned than `(Ad', C' g)` at small `Ts`), with
//!   `g = [1, 1]` (the single-output reduction that makes the gain unique:
//!   `Lp = l g'`); `kalman` takes `Lp` from the DARE of the dual system, the steady-state
//!   Kalman filter of process noise `Bd w`, `E w^2 = kalman_qw`, and measurement noise
//!   `diag(kalman_r1, kalman_r2)`.

use fmu_core::Values;
use model_description::{BaseUnit, RealType, Unit, declare_enumeration};
use nalgebra::{Complex, DMatrix, SMatrix};
use state_feedback as sf;

use crate::Var;
use crate::design::{Design, DesignInput, Method, g};

const fn unit(name: &'static str, kg: i8, m: i8, s: i8, a: i8, rad: i8) -> Unit {
    Unit {
        name,
        base: BaseUnit { kg, m, s, a, rad },
        display_units: &[],
    }
}
const fn real_type(name: &'static str, unit: &'static Unit) -> RealType {
    RealType {
        name,
        quantity: "",
        unit,
        display_unit: None,
    }
}
const V2: Unit = unit("V2", 2, 4, -6, -2, 0);
const RAD2: Unit = unit("rad2", 0, 0, 0, 0, 2);
const V_PER_RAD_S: Unit = unit("V/(rad.s)", 1, 2, -4, -1, -1);
/// Variance of a voltage (V^2): the Kalman filter's process noise.
pub const VOLTAGE_VARIANCE: RealType = real_type("VoltageVariance", &V2);
/// Variance of an angle (rad^2): the Kalman filter's measurement noise.
pub const ANGLE_VARIANCE: RealType = real_type("AngleVariance", &RAD2);
/// Gain on the arm error's integral (V/(rad.s)).
pub const INTEGRAL_GAIN: RealType = real_type("IntegralGain", &V_PER_RAD_S);

declare_enumeration! {
    /// Which state the control law is fed.
    pub enum Kind;
    pub const ESTIMATOR_KIND = "Estimator", "Which state the control law is fed";
    None = 0, "none", "the four state inputs as given";
    DerivativeFilter = 1, "derivative_filter", "measured angles, velocities by the filtered differentiator wc s/(s + wc)";
    Observer = 2, "observer", "discrete Luenberger observer (current form) on the ZOH model";
    Kalman = 3, "kalman", "steady-state discrete Kalman filter (current form): LQG";
}

pub use pendulum::{Matrix4, Vector4};
/// The estimator's gain: from the two measured angles to the four states.
pub type Gain = SMatrix<f64, 4, 2>;

/// The estimator's parameters.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct EstimatorInput {
    pub kind: Kind,
    pub filter_cutoff: f64,
    pub observer_speed: f64,
    pub kalman_qw: f64,
    pub kalman_r: [f64; 2],
    pub initial_estimate: [f64; 4],
}

/// A designed estimator.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Estimator {
    pub kind: Kind,
    pub ts: f64,
    pub ad: Matrix4,
    pub bd: Vector4,
    /// Predictor gain `Lp` (zero for none and the derivative filter).
    pub lp: Gain,
    /// Current-form gain `Lc = Ad^-1 Lp`.
    pub lc: Gain,
    /// Pole of the derivative filter, `exp(-wc Ts)`.
    pub filter_pole: f64,
    pub initial_estimate: [f64; 4],
}

/// What the estimator carries from one sample to the next.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct EstimatorState {
    /// `x_pred[k]` (observer, Kalman).
    pub predicted: [f64; 4],
    /// The angles and velocity estimates of the previous sample (derivative filter).
    pub previous_angles: [f64; 2],
    pub velocities: [f64; 2],
    /// Whether a sample has been taken yet.
    pub started: bool,
}

impl EstimatorState {
    pub const WORDS: usize = 9;

    pub fn new(initial: [f64; 4]) -> Self {
        EstimatorState {
            predicted: initial,
            previous_angles: [0.0; 2],
            velocities: [0.0; 2],
            started: false,
        }
    }

    pub fn save(&self, words: &mut Vec<f64>) {
        words.extend_from_slice(&self.predicted);
        words.extend_from_slice(&self.previous_angles);
        words.extend_from_slice(&self.velocities);
        words.push(f64::from(u8::from(self.started)));
    }

    pub fn restore(words: &[f64]) -> Result<Self, String> {
        let [p0, p1, p2, p3, a0, a1, w0, w1, started] = words else {
            return Err(format!("expected {} estimator words", Self::WORDS));
        };
        Ok(EstimatorState {
            predicted: [*p0, *p1, *p2, *p3],
            previous_angles: [*a0, *a1],
            velocities: [*w0, *w1],
            started: *started != 0.0,
        })
    }
}

fn c_matrix() -> SMatrix<f64, 2, 4> {
    SMatrix::<f64, 2, 4>::new(1.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0)
}

impl Estimator {
    /// Designs the estimator on the continuous model `(a, b)` sampled at `ts`;
    /// `controller_poles` are the controller's closed-loop poles in the s-plane.
    pub fn design(
        input: &EstimatorInput,
        a: &DMatrix<f64>,
        b: &DMatrix<f64>,
        ts: f64,
        controller_poles: &[Complex<f64>; 4],
    ) -> Result<Estimator, String> {
        let (ad_d, bd_d) = sf::c2d_zoh(a, b, ts).map_err(|e| e.to_string())?;
        let ad = Matrix4::from_fn(|i, j| ad_d[(i, j)]);
        let bd = Vector4::from_fn(|i, _| bd_d[(i, 0)]);
        let c = c_matrix();
        let mut lp = Gain::zeros();
        match input.kind {
            Kind::None | Kind::DerivativeFilter => {}
            Kind::Observer => {
                if input.observer_speed <= 0.0 {
                    return Err(format!(
                        "parameter observer_speed = {} is invalid: must be positive",
                        input.observer_speed
                    ));
                }
                // eig(Ad - l g'C) = z_i  <=>  eig(F - (l / Ts) g'C) = (z_i - 1) / Ts with
                // F = (Ad - I) / Ts: the same placement, but the observability matrix of
                // (F, g'C) is as well conditioned as the continuous model's, where that of
                // (Ad, g'C) has nearly equal rows at small Ts.
                let shifted: Vec<Complex<f64>> = controller_poles
                    .iter()
                    .map(|s| ((s * input.observer_speed * ts).exp() - 1.0) / ts)
                    .collect();
                let f = (&ad_d - DMatrix::identity(4, 4)) / ts;
                let cg = DMatrix::from_row_slice(4, 1, &[1.0, 1.0, 0.0, 0.0]);
                let k = sf::place(&f.transpose(), &cg, &shifted).map_err(|e| {
                    format!(
                        "observer design (observer_speed = {}): {e}",
                        input.observer_speed
                    )
                })?;
                for i in 0..4 {
                    lp[(i, 0)] = k[(0, i)] * ts;
                    lp[(i, 1)] = k[(0, i)] * ts;
                }
            }
            Kind::Kalman => {
                for (name, value) in [
                    ("kalman_qw", input.kalman_qw),
                    ("kalman_r1", input.kalman_r[0]),
                    ("kalman_r2", input.kalman_r[1]),
                ] {
                    if value <= 0.0 {
                        return Err(format!(
                            "parameter {name} = {} is invalid: a noise variance must be positive",
                            g(value)
                        ));
                    }
                }
                let w = &bd_d * bd_d.transpose() * input.kalman_qw;
                let v = DMatrix::from_diagonal(&nalgebra::DVector::from_row_slice(&input.kalman_r));
                let cd = DMatrix::from_fn(2, 4, |i, j| c[(i, j)]);
                let s = sf::dare(&ad_d.transpose(), &cd.transpose(), &w, &v).map_err(|e| {
                    format!("Kalman filter design (kalman_qw, kalman_r1, kalman_r2): {e}")
                })?;
                for i in 0..4 {
                    for j in 0..2 {
                        lp[(i, j)] = s.k[(j, i)];
                    }
                }
            }
        }
        let lc = ad
            .try_inverse()
            .ok_or("the sampled model's state matrix is singular")?
            * lp;
        if input.filter_cutoff <= 0.0 {
            return Err(format!(
                "parameter filter_cutoff = {} is invalid: must be positive",
                input.filter_cutoff
            ));
        }
        let est = Estimator {
            kind: input.kind,
            ts,
            ad,
            bd,
            lp,
            lc,
            filter_pole: (-input.filter_cutoff * ts).exp(),
            initial_estimate: input.initial_estimate,
        };
        if lp.iter().chain(lc.iter()).any(|x| !x.is_finite()) {
            return Err("the estimator design gave a non-finite gain".into());
        }
        Ok(est)
    }

    /// The state estimate at a sample from the inputs `x_in` (only the angles count
    /// unless the kind is none).
    pub fn estimate(&self, state: &EstimatorState, x_in: [f64; 4]) -> [f64; 4] {
        let y = [x_in[0], x_in[1]];
        match self.kind {
            Kind::None => x_in,
            Kind::DerivativeFilter => {
                if !state.started {
                    return [y[0], y[1], 0.0, 0.0];
                }
                let a = self.filter_pole;
                let w = |i: usize| {
                    a * state.velocities[i]
                        + (1.0 - a) * (y[i] - state.previous_angles[i]) / self.ts
                };
                [y[0], y[1], w(0), w(1)]
            }
            Kind::Observer | Kind::Kalman => {
                let xp = Vector4::from(state.predicted);
                let innovation = nalgebra::Vector2::new(y[0], y[1]) - c_matrix() * xp;
                let xb = xp + self.lc * innovation;
                [xb[0], xb[1], xb[2], xb[3]]
            }
        }
    }

    /// `d(estimate) / d[theta1, theta2]` at a sample (the estimate is affine in the angles).
    pub fn angle_jacobian(&self, state: &EstimatorState) -> [[f64; 2]; 4] {
        match self.kind {
            Kind::None => [[1.0, 0.0], [0.0, 1.0], [0.0, 0.0], [0.0, 0.0]],
            Kind::DerivativeFilter => {
                let c = if state.started {
                    (1.0 - self.filter_pole) / self.ts
                } else {
                    0.0
                };
                [[1.0, 0.0], [0.0, 1.0], [c, 0.0], [0.0, c]]
            }
            Kind::Observer | Kind::Kalman => {
                std::array::from_fn(|i| [self.lc[(i, 0)], self.lc[(i, 1)]])
            }
        }
    }

    /// Advances the estimator after the sample with estimate `x_bar` and output `u`.
    pub fn advance(&self, state: &mut EstimatorState, x_bar: [f64; 4], u: f64) {
        state.previous_angles = [x_bar[0], x_bar[1]];
        state.velocities = [x_bar[2], x_bar[3]];
        let next = self.ad * Vector4::from(x_bar) + self.bd * u;
        state.predicted = [next[0], next[1], next[2], next[3]];
        state.started = true;
    }
}

/// The LQI gain: discrete LQR of the ZOH model augmented with the arm error's running
/// sum `z[k+1] = z[k] + Ts (theta1[k] - theta1_ref)`, weights `diag(q1..q4, q_i)`, `r`.
/// Returns `(K, k_i)` for `u = -K (x - x_ref) - k_i z`.
pub fn lqi_gain(
    a: &DMatrix<f64>,
    b: &DMatrix<f64>,
    ts: f64,
    q: [f64; 4],
    q_i: f64,
    r: f64,
) -> Result<([f64; 4], f64), String> {
    if q_i <= 0.0 {
        return Err(format!(
            "parameter q_i = {q_i} is invalid: the integral weight must be positive"
        ));
    }
    let (ad, bd) = sf::c2d_zoh(a, b, ts).map_err(|e| e.to_string())?;
    let mut aa = DMatrix::zeros(5, 5);
    aa.view_mut((0, 0), (4, 4)).copy_from(&ad);
    aa[(4, 0)] = ts;
    aa[(4, 4)] = 1.0;
    let mut ba = DMatrix::zeros(5, 1);
    ba.view_mut((0, 0), (4, 1)).copy_from(&bd);
    let qa = DMatrix::from_diagonal(&nalgebra::DVector::from_row_slice(&[
        q[0], q[1], q[2], q[3], q_i,
    ]));
    let ra = DMatrix::from_element(1, 1, r);
    let s = sf::dare(&aa, &ba, &qa, &ra)
        .map_err(|e| format!("LQI design with q1..q4 = {q:?}, q_i = {q_i}, r = {r}: {e}"))?;
    let k = [s.k[(0, 0)], s.k[(0, 1)], s.k[(0, 2)], s.k[(0, 3)]];
    let ki = s.k[(0, 4)];
    if k.iter().any(|x| !x.is_finite()) || !ki.is_finite() {
        return Err("the LQI design gave a non-finite gain".into());
    }
    Ok((k, ki))
}

/// Integral action in use: the LQI gain on the state and on the integral.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Integral {
    pub k: [f64; 4],
    pub ki: f64,
    pub anti_windup: bool,
}

/// The output-feedback part of the controller, when anything but plain state feedback
/// of the inputs is asked for.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct OutputFeedback {
    pub estimator: Estimator,
    pub integral: Option<Integral>,
}

/// Reads the estimator and integral-action parameters and designs both; `None` when
/// `estimator = none` and `integral_action = false` (plain state feedback).
pub fn design_from(
    v: &Values,
    input: &DesignInput,
    design: &Design,
) -> Result<Option<OutputFeedback>, String> {
    let kind = Kind::of_parameter("estimator", v.integer(Var::estimator))?;
    let integral_action = v.boolean(Var::integral_action);
    if kind == Kind::None && !integral_action {
        return Ok(None);
    }
    let (a, b) = input.plant.linearize_upright();
    let a = DMatrix::from_fn(4, 4, |i, j| a[(i, j)]);
    let b = DMatrix::from_fn(4, 1, |i, _| b[i]);
    let ts = input.sample_period;
    let estimator = Estimator::design(
        &EstimatorInput {
            kind,
            filter_cutoff: v.real(Var::filter_cutoff),
            observer_speed: v.real(Var::observer_speed),
            kalman_qw: v.real(Var::kalman_qw),
            kalman_r: [v.real(Var::kalman_r1), v.real(Var::kalman_r2)],
            initial_estimate: [
                v.real(Var::theta1_hat_0),
                v.real(Var::theta2_hat_0),
                v.real(Var::omega1_hat_0),
                v.real(Var::omega2_hat_0),
            ],
        },
        &a,
        &b,
        ts,
        &design.closed_loop_poles,
    )?;
    let integral = if integral_action {
        if input.method != Method::Dlqr {
            return Err("parameter integral_action = true requires design = dlqr (LQI)".into());
        }
        let (k, ki) = lqi_gain(&a, &b, ts, input.q, v.real(Var::q_i), input.r)?;
        Some(Integral {
            k,
            ki,
            anti_windup: v.boolean(Var::anti_windup),
        })
    } else {
        None
    };
    Ok(Some(OutputFeedback {
        estimator,
        integral,
    }))
}
