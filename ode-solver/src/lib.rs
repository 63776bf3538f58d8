//! An allocation-free embedded Runge-Kutta solver: Dormand-Prince 5(4).
//!
//! [`DormandPrince`] integrates `y' = f(t, y)` for a fixed-size state `SVector<f64, N>` with
//! the 7-stage Dormand-Prince pair (5th-order solution propagated, 4th-order embedded error
//! estimate, first-same-as-last), adaptive step size with a PI controller, and exact landing
//! on the requested end time. Everything lives on the stack; nothing is allocated.
//!
//! It is built for co-simulation (an FMU's `fmi2DoStep`):
//!
//! - [`DormandPrince::integrate`] goes from `t0` to exactly `t1` (the final time is `t1`
//!   bit for bit, and `f` is never evaluated outside `[t0, t1]`);
//! - on error the state is left untouched (so the FMU can report `fmi2Discard` and keep its
//!   state), and so is the carried step size;
//! - the only state carried from one call to the next is the step-size proposal
//!   [`h_next`](DormandPrince::h_next): saving and restoring it (with the state vector)
//!   reproduces a run bit for bit.
//!
//! ```
//! use nalgebra::SVector;
//! use ode_solver::DormandPrince;
//!
//! let mut solver = DormandPrince::<1>::new(1e-10, 1e-10);
//! let mut y = SVector::<f64, 1>::new(1.0);
//! let stats = solver.integrate(|_t, y| -y, 0.0, 1.0, &mut y).unwrap();
//! assert!((y[0] - (-1.0f64).exp()).abs() < 1e-9);
//! assert!(stats.steps > 0);
//! ```

use core::fmt;

use nalgebra::SVector;

/// Counters of one [`DormandPrince::integrate`] call.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Stats {
    /// Accepted steps.
    pub steps: usize,
    /// Rejected step attempts (error too large, or a non-finite derivative or error).
    pub rejected: usize,
    /// Evaluations of the right-hand side `f`.
    pub evaluations: usize,
}

/// Why [`DormandPrince::integrate`] failed. In every case the state passed in is unchanged.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum SolverError {
    /// `t1 < t0`, or `t0` or `t1` is not finite.
    InvalidInterval,
    /// `rtol` is negative or not finite, or `atol` is not positive and finite.
    InvalidTolerance,
    /// The step size had to fall below the minimum (`h_min`, or the resolution of `t`) to
    /// meet the tolerance, at time `t` (the time reached).
    StepSizeTooSmall {
        /// Time reached.
        t: f64,
        /// The step size that would have been needed next.
        h: f64,
    },
    /// `max_steps` step attempts were made without reaching `t1`; `t` is the time reached.
    TooManySteps {
        /// Time reached.
        t: f64,
    },
    /// The derivative (or the state) was not finite at time `t` and did not become finite
    /// with smaller steps.
    NonFiniteDerivative {
        /// Time reached.
        t: f64,
    },
}

impl fmt::Display for SolverError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match *self {
            SolverError::InvalidInterval => write!(
                f,
                "invalid integration interval: the end time must be finite and not before the start time"
            ),
            SolverError::InvalidTolerance => write!(
                f,
                "invalid tolerances: rtol must be finite and not negative, atol finite and positive"
            ),
            SolverError::StepSizeTooSmall { t, h } => write!(
                f,
                "step size too small: the solver would need a step of {h:e} s at t = {t} s to meet the tolerance"
            ),
            SolverError::TooManySteps { t } => write!(
                f,
                "too many steps: the step limit was reached at t = {t} s before the end of the interval"
            ),
            SolverError::NonFiniteDerivative { t } => write!(
                f,
                "the derivative is not finite (NaN or infinite) at t = {t} s, even with the smallest step"
            ),
        }
    }
}

impl SolverError {
    /// The same error with its time shifted by `offset` (a model integrating in the time
    /// since a start reports the absolute time).
    pub fn at_time_offset(self, offset: f64) -> SolverError {
        match self {
            SolverError::StepSizeTooSmall { t, h } => {
                SolverError::StepSizeTooSmall { t: offset + t, h }
            }
            SolverError::TooManySteps { t } => SolverError::TooManySteps { t: offset + t },
            SolverError::NonFiniteDerivative { t } => {
                SolverError::NonFiniteDerivative { t: offset + t }
            }
            other => other,
        }
    }
}

impl std::error::Error for SolverError {}

// Dormand-Prince 5(4) coefficients.
const C2: f64 = 1.0 / 5.0;
const C3: f64 = 3.0 / 10.0;
const C4: f64 = 4.0 / 5.0;
const C5: f64 = 8.0 / 9.0;

const A21: f64 = 1.0 / 5.0;
const A31: f64 = 3.0 / 40.0;
const A32: f64 = 9.0 / 40.0;
const A41: f64 = 44.0 / 45.0;
const A42: f64 = -56.0 / 15.0;
const A43: f64 = 32.0 / 9.0;
const A51: f64 = 19372.0 / 6561.0;
const A52: f64 = -25360.0 / 2187.0;
const A53: f64 = 64448.0 / 6561.0;
const A54: f64 = -212.0 / 729.0;
const A61: f64 = 9017.0 / 3168.0;
const A62: f64 = -355.0 / 33.0;
const A63: f64 = 46732.0 / 5247.0;
const A64: f64 = 49.0 / 176.0;
const A65: f64 = -5103.0 / 18656.0;
// The 5th-order weights (also the 7th stage's row: FSAL).
const B1: f64 = 35.0 / 384.0;
const B3: f64 = 500.0 / 1113.0;
const B4: f64 = 125.0 / 192.0;
const B5: f64 = -2187.0 / 6784.0;
const B6: f64 = 11.0 / 84.0;
// 5th-order minus 4th-order weights: the local error estimate.
const E1: f64 = 71.0 / 57600.0;
const E3: f64 = -71.0 / 16695.0;
const E4: f64 = 71.0 / 1920.0;
const E5: f64 = -17253.0 / 339200.0;
const E6: f64 = 22.0 / 525.0;
const E7: f64 = -1.0 / 40.0;

/// Safety factor of the step-size controller.
const SAFETY: f64 = 0.9;
/// Largest growth of the step from one step to the next.
const MAX_GROWTH: f64 = 10.0;
/// Largest shrinking of the step from one step to the next.
const MIN_SHRINK: f64 = 0.2;
/// PI controller exponents (proportional on the current error, integral on the previous).
const ALPHA: f64 = 0.17;
const BETA: f64 = 0.04;
/// The final step may be stretched by up to this factor to avoid a sliver step.
const STRETCH: f64 = 1.05;

/// The Dormand-Prince 5(4) integrator for an `N`-dimensional state.
///
/// Settings are public fields; the step-size proposal carried between calls is reached with
/// [`h_next`](Self::h_next) and [`set_h_next`](Self::set_h_next).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct DormandPrince<const N: usize> {
    /// Relative tolerance (default `1e-6`).
    pub rtol: f64,
    /// Absolute tolerance (default `1e-9`); must be positive.
    pub atol: f64,
    /// Largest number of step attempts (accepted and rejected) in one `integrate` call
    /// (default `100_000`).
    pub max_steps: usize,
    /// Smallest step size allowed when a step has to shrink (default `0`: only the
    /// resolution of `t`, about `4 eps |t|`, limits it). The last step of an interval may be
    /// shorter, to land on `t1`.
    pub h_min: f64,
    /// Largest step size (default infinity).
    pub h_max: f64,
    /// The step size to try first in the next call; `0` = choose one.
    h_next: f64,
}

impl<const N: usize> Default for DormandPrince<N> {
    /// `rtol = 1e-6`, `atol = 1e-9`.
    fn default() -> Self {
        Self::new(1e-6, 1e-9)
    }
}

/// Weighted RMS norm of `v` with weights `1 / (atol + rtol * max(|a|, |b|))`.
#[inline(always)]
fn rms_norm<const N: usize>(
    v: &SVector<f64, N>,
    a: &SVector<f64, N>,
    b: &SVector<f64, N>,
    rtol: f64,
    atol: f64,
) -> f64 {
    if N == 0 {
        return 0.0;
    }
    let mut sum = 0.0;
    for i in 0..N {
        let sc = atol + rtol * a[i].abs().max(b[i].abs());
        let r = v[i] / sc;
        sum += r * r;
    }
    (sum / N as f64).sqrt()
}

#[inline(always)]
fn all_finite<const N: usize>(v: &SVector<f64, N>) -> bool {
    v.iter().all(|x| x.is_finite())
}

/// Why the last attempt was rejected.
#[derive(Clone, Copy, PartialEq)]
enum Rejection {
    ErrorTooLarge,
    NonFinite,
}

impl<const N: usize> DormandPrince<N> {
    /// A solver with the given tolerances and the default other settings.
    pub fn new(rtol: f64, atol: f64) -> Self {
        DormandPrince {
            rtol,
            atol,
            max_steps: 100_000,
            h_min: 0.0,
            h_max: f64::INFINITY,
            h_next: 0.0,
        }
    }

    /// The step size the next [`integrate`](Self::integrate) call tries first (`0` = it will
    /// choose one). Save it with the state to replay a run bit for bit.
    pub fn h_next(&self) -> f64 {
        self.h_next
    }

    /// Sets the step size the next call tries first; `0` (and anything not positive and
    /// finite) means "choose an initial step".
    pub fn set_h_next(&mut self, h: f64) {
        self.h_next = if h.is_finite() && h > 0.0 { h } else { 0.0 };
    }

    /// Forgets the carried step size (as after construction).
    pub fn reset(&mut self) {
        self.h_next = 0.0;
    }

    /// Integrates `y' = f(t, y)` from `t0` to exactly `t1`, replacing `y` by `y(t1)`.
    ///
    /// On error `y` and the carried step size are left as they were. `t1 == t0` succeeds
    /// without evaluating `f`. `f` is only evaluated at times in `[t0, t1]`, and at `t0`
    /// first (its value there is not cached between calls, so `f` may change between
    /// calls, e.g. with a new input).
    pub fn integrate<F>(
        &mut self,
        mut f: F,
        t0: f64,
        t1: f64,
        y: &mut SVector<f64, N>,
    ) -> Result<Stats, SolverError>
    where
        F: FnMut(f64, &SVector<f64, N>) -> SVector<f64, N>,
    {
        if !(t0.is_finite() && t1.is_finite()) || t1 < t0 {
            return Err(SolverError::InvalidInterval);
        }
        let (rtol, atol) = (self.rtol, self.atol);
        if !(rtol.is_finite() && atol.is_finite() && rtol >= 0.0 && atol > 0.0) {
            return Err(SolverError::InvalidTolerance);
        }
        let mut stats = Stats::default();
        if t1 == t0 {
            return Ok(stats);
        }
        let h_max = if self.h_max > 0.0 {
            self.h_max
        } else {
            f64::INFINITY
        };
        let h_min = if self.h_min.is_finite() {
            self.h_min.max(0.0)
        } else {
            0.0
        };

        let mut t = t0;
        let mut yc = *y;
        if !all_finite(&yc) {
            return Err(SolverError::NonFiniteDerivative { t });
        }
        let mut k1 = f(t, &yc);
        stats.evaluations += 1;
        if !all_finite(&k1) {
            return Err(SolverError::NonFiniteDerivative { t });
        }

        // The controller's proposal (never clipped to the interval).
        let mut h = if self.h_next > 0.0 && self.h_next.is_finite() {
            self.h_next
        } else {
            self.initial_step(&mut f, t0, t1, &yc, &k1, h_max, &mut stats)
        }
        .min(h_max);
        // Smallest step allowed (when it is not the final one): h_min, or a few units of the
        // last place of t (below that, t + h rounds to t).
        let floor = |t: f64| h_min.max(4.0 * f64::EPSILON * t.abs().max(t1.abs()));
        h = h.max(floor(t0));
        let mut err_prev = 1.0_f64; // neutral PI memory at the start of every call
        // Why the current step was last rejected (None: not rejected yet).
        let mut rejected: Option<Rejection> = None;

        loop {
            let remaining = t1 - t;
            if h < remaining && h < floor(t) {
                return Err(match rejected {
                    Some(Rejection::NonFinite) => SolverError::NonFiniteDerivative { t },
                    _ => SolverError::StepSizeTooSmall { t, h },
                });
            }
            // Land on t1: stretch the step a little or halve the rest, never leave a sliver.
            let (h_try, last) = if remaining <= STRETCH * h {
                (remaining, true)
            } else if remaining < 2.0 * h {
                (0.5 * remaining, false)
            } else {
                (h, false)
            };
            if stats.steps + stats.rejected >= self.max_steps {
                return Err(SolverError::TooManySteps { t });
            }
            let t_end = if last { t1 } else { t + h_try };

            let k2 = f(t + C2 * h_try, &(yc + (h_try * A21) * k1));
            let k3 = f(t + C3 * h_try, &(yc + h_try * (A31 * k1 + A32 * k2)));
            let k4 = f(
                t + C4 * h_try,
                &(yc + h_try * (A41 * k1 + A42 * k2 + A43 * k3)),
            );
            let k5 = f(
                t + C5 * h_try,
                &(yc + h_try * (A51 * k1 + A52 * k2 + A53 * k3 + A54 * k4)),
            );
            let k6 = f(
                t_end,
                &(yc + h_try * (A61 * k1 + A62 * k2 + A63 * k3 + A64 * k4 + A65 * k5)),
            );
            let y_new = yc + h_try * (B1 * k1 + B3 * k3 + B4 * k4 + B5 * k5 + B6 * k6);
            let k7 = f(t_end, &y_new);
            stats.evaluations += 6;
            let err_vec = h_try * (E1 * k1 + E3 * k3 + E4 * k4 + E5 * k5 + E6 * k6 + E7 * k7);
            let err = rms_norm(&err_vec, &yc, &y_new, rtol, atol);

            let finite = err.is_finite() && all_finite(&y_new) && all_finite(&k7);
            if finite && err <= 1.0 {
                let mut fac = if err == 0.0 {
                    MAX_GROWTH
                } else {
                    SAFETY * err.powf(-ALPHA) * err_prev.powf(BETA)
                };
                fac = fac.clamp(MIN_SHRINK, MAX_GROWTH);
                if rejected.is_some() {
                    fac = fac.min(1.0);
                }
                let mut h_new = (h_try * fac).min(h_max);
                if h_try < h && rejected.is_none() {
                    // The step was shortened only to land on t1: keep the proposal.
                    h_new = h_new.max(h);
                }
                err_prev = err.max(1e-4);
                stats.steps += 1;
                t = t_end;
                yc = y_new;
                k1 = k7;
                h = h_new;
                rejected = None;
                if last {
                    break;
                }
            } else {
                stats.rejected += 1;
                let cause = if finite {
                    Rejection::ErrorTooLarge
                } else {
                    Rejection::NonFinite
                };
                rejected = Some(cause);
                let fac = match cause {
                    Rejection::ErrorTooLarge => (SAFETY * err.powf(-ALPHA)).max(MIN_SHRINK),
                    Rejection::NonFinite => MIN_SHRINK,
                };
                h = h_try * fac;
            }
        }

        *y = yc;
        self.h_next = h;
        Ok(stats)
    }

    /// The initial step size heuristic of Hairer, Norsett and Wanner (Solving ODEs I,
    /// section II.4): a step for which an explicit Euler step would make a local error of
    /// about 1% of the tolerance, refined with an estimate of the second derivative.
    #[allow(clippy::too_many_arguments)]
    fn initial_step<F>(
        &self,
        f: &mut F,
        t0: f64,
        t1: f64,
        y0: &SVector<f64, N>,
        f0: &SVector<f64, N>,
        h_max: f64,
        stats: &mut Stats,
    ) -> f64
    where
        F: FnMut(f64, &SVector<f64, N>) -> SVector<f64, N>,
    {
        let (rtol, atol) = (self.rtol, self.atol);
        let h_max = h_max.min(t1 - t0);
        let d0 = rms_norm(y0, y0, y0, rtol, atol);
        let d1 = rms_norm(f0, y0, y0, rtol, atol);
        let h0 = if d0 < 1e-5 || d1 < 1e-5 {
            1e-6
        } else {
            0.01 * d0 / d1
        }
        .min(h_max);
        let y1 = y0 + h0 * f0;
        let f1 = f((t0 + h0).min(t1), &y1);
        stats.evaluations += 1;
        let d2 = rms_norm(&(f1 - f0), y0, y0, rtol, atol) / h0;
        if !d2.is_finite() {
            // The trial point is already bad: start small and let the step control work.
            return h0 * 1e-3;
        }
        let dmax = d1.max(d2);
        let h1 = if dmax <= 1e-15 {
            (h0 * 1e-3).max(1e-6)
        } else {
            (0.01 / dmax).powf(0.2)
        };
        (100.0 * h0).min(h1).min(h_max)
    }
}
