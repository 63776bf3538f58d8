//! The sampled control law: the sample instants, the mode and the control
//! signal at each sample, the estimator and the integral action, and the
//! design's results written to the calculated parameters.

use super::*;

impl Controller {
    pub(crate) fn is_sample_instant(&self) -> bool {
        self.sample_at_communication_points
            || (self.time - self.sample_time(self.next_sample)).abs() <= self.sample_slack()
    }

    /// Sample instant `k`, as the time since the start.
    pub(crate) fn sample_time(&self, k: u64) -> f64 {
        k as f64 * self.sample_period
    }

    /// How far a communication point may be from a sample instant and still
    /// count as one (masters compute time as sums or products of step sizes).
    pub(crate) fn sample_slack(&self) -> f64 {
        1e-6 * self.sample_period
    }

    /// The sample counter a run leaves: none before the run; while sampling on the grid, the
    /// next sample instant not in the past and the last one taken not in the future.
    pub(crate) fn check_sample_counter(&self) -> Result<(), String> {
        let (k, t, slack) = (self.next_sample, self.time, self.sample_slack());
        let wrong = |why: &str| {
            Err(format!(
                "the sample counter {k} does not fit the time {} since the start (sample_period                  {}): {why}",
                g(t),
                g(self.sample_period)
            ))
        };
        if !self.initialized {
            return if k == 0 && t == 0.0 {
                Ok(())
            } else {
                wrong("before the run both are 0")
            };
        }
        if self.sample_at_communication_points {
            return Ok(());
        }
        if self.sample_time(k) < t - slack {
            return wrong("the next sample instant is in the past");
        }
        if k > 0 && self.sample_time(k - 1) > t + slack {
            return wrong("the last sample taken is in the future");
        }
        Ok(())
    }

    /// The MPC's record in a restored state: a move the controller computes for its state,
    /// and held QP outputs a sample can leave.
    pub(crate) fn check_mpc_record(&mut self) -> Result<(), String> {
        let (status, iterations, time) = self.held_qp;
        if !(mpc::NONE..=mpc::FALLBACK).contains(&status)
            || iterations < 0
            || !(time.is_finite() && time >= 0.0)
            || (self.mpc.is_none() && (status, iterations, time) != (mpc::NONE, 0, 0.0))
        {
            return Err(format!(
                "qp_status, qp_iterations, qp_solve_time = {status}, {iterations}, {} in the \
                 state are not values a sample leaves{}",
                g(time),
                if self.mpc.is_none() {
                    " without MPC"
                } else {
                    ""
                }
            ));
        }
        match (&mut self.mpc, &self.last_move) {
            (Some(mpc), Some(stored)) => mpc::is_reproduced(mpc, stored),
            (None, Some(_)) => Err("an MPC move in the state, but design is not mpc".into()),
            _ => Ok(()),
        }
    }

    /// `(x - x_ref)` of the inputs; with swing-up, about the nearest upright.
    pub(crate) fn error(&self, v: &Values) -> [f64; 4] {
        let mut e = STATE.map(|s| v.real(s));
        e[0] -= v.real(Var::theta1_ref);
        if self.swing_up {
            e[1] = wrap_angle(e[1]);
        }
        e
    }

    /// The mode for the inputs at this sample instant.
    pub(crate) fn sampled_mode(&self, v: &Values) -> Mode {
        if self.swing_up {
            self.law
                .next_mode(self.mode, v.real(Var::theta2), v.real(Var::omega2))
        } else {
            Mode::Balance
        }
    }

    /// u at a sample instant: the swing-up law, the MPC or the state feedback, limited.
    pub(crate) fn sampled_u(&mut self, v: &Values, mode: Mode) -> f64 {
        if self.swing_up && mode == Mode::SwingUp {
            let u = self.law.voltage(STATE.map(|s| v.real(s)));
            u.clamp(-self.u_max, self.u_max)
        } else if self.mpc.is_some() && self.initialized {
            self.mpc_move(v).u
        } else {
            self.control_law(v)
        }
    }

    /// The state the control law acts on: `x_hat - x_ref` (or `x - x_ref`).
    pub(crate) fn law_error(&self, v: &Values) -> [f64; 4] {
        match (&self.output_feedback, self.initialized) {
            (Some(of), true) => {
                let mut e = of
                    .estimator
                    .estimate(&self.estimator_state, STATE.map(|s| v.real(s)));
                e[0] -= v.real(Var::theta1_ref);
                e
            }
            _ => self.error(v),
        }
    }

    /// The MPC move for the inputs at this sample, computed once per state.
    pub(crate) fn mpc_move(&mut self, v: &Values) -> &SampleMove {
        let e = self.law_error(v);
        let known = self.last_move.as_ref().is_some_and(|m| m.is_for(&e));
        if !known && let Some(mpc) = self.mpc.as_mut() {
            self.last_move = Some(mpc::solve(mpc, e));
        }
        self.last_move.as_ref().unwrap_or(&NO_MOVE)
    }

    pub(crate) fn initial_mode(&self) -> Mode {
        if self.swing_up {
            Mode::SwingUp
        } else {
            Mode::Balance
        }
    }

    /// The estimate and the unclipped and clipped voltage at a sample, with output feedback.
    pub(crate) fn output_feedback_law(
        &self,
        of: &OutputFeedback,
        v: &Values,
    ) -> ([f64; 4], f64, f64) {
        let x = of
            .estimator
            .estimate(&self.estimator_state, STATE.map(|s| v.real(s)));
        let mut e = x;
        e[0] -= v.real(Var::theta1_ref);
        let (k, ki) = of.integral.map_or((self.k, 0.0), |i| (i.k, i.ki));
        let raw = -k.iter().zip(e).map(|(k, e)| k * e).sum::<f64>() - ki * self.integral;
        (x, raw, raw.clamp(-self.u_max, self.u_max))
    }

    /// Takes the sample at the start of a step: the estimator and the integral advance.
    pub(crate) fn take_sample(&mut self, v: &Values, u: f64) {
        let Some(of) = self.output_feedback else {
            self.held_estimate = STATE.map(|s| v.real(s));
            return;
        };
        let (x, raw, _) = self.output_feedback_law(&of, v);
        if let Some(integral) = of.integral {
            let error = x[0] - v.real(Var::theta1_ref);
            // Conditional integration: not while u is clipped and the integral would
            // push it further into the limit.
            let winding = raw.abs() > self.u_max && raw * (-integral.ki * error) > 0.0;
            if !(integral.anti_windup && winding) {
                self.integral += self.sample_period * error;
            }
        }
        of.estimator.advance(&mut self.estimator_state, x, u);
        self.held_estimate = x;
    }

    fn control_law(&self, v: &Values) -> f64 {
        if let (Some(of), true) = (&self.output_feedback, self.initialized) {
            return self.output_feedback_law(of, v).2;
        }
        let e = self.error(v);
        let u: f64 = -self.k.iter().zip(e).map(|(k, e)| k * e).sum::<f64>();
        // An invalid limit (<= 0) is only possible before initialization, which rejects it.
        if self.u_max > 0.0 {
            u.clamp(-self.u_max, self.u_max)
        } else {
            u
        }
    }

    /// Designs the output feedback for the parameters and shows its gains.
    pub(crate) fn apply_output_feedback(
        &mut self,
        input: &DesignInput,
        d: &Design,
        v: &mut Values,
    ) -> Result<(), String> {
        self.output_feedback = estimator::design_from(v, input, d)?;
        let of = self.output_feedback;
        let lp = of.map(|o| o.estimator.lp);
        for (i, row) in L_VARS.iter().enumerate() {
            for (j, var) in row.iter().enumerate() {
                v.set_real(*var, lp.map_or(0.0, |l| l[(i, j)]));
            }
        }
        let integral = of.and_then(|o| o.integral);
        v.set_real(Var::K_i, integral.map_or(0.0, |i| i.ki));
        if let Some(i) = integral {
            for (var, k) in K_VARS.iter().zip(i.k) {
                v.set_real(*var, k);
            }
        }
        Ok(())
    }

    pub(crate) fn apply(&mut self, d: &Design, v: &mut Values) {
        self.k = d.k;
        for i in 0..4 {
            v.set_real(K_VARS[i], d.k[i]);
            v.set_real(CL_RE[i], d.closed_loop_poles[i].re);
            v.set_real(CL_IM[i], d.closed_loop_poles[i].im);
        }
        v.set_integer(Var::ctrb_rank, d.controllability_rank as i32);
        v.set_real(Var::ctrb_cond, d.controllability_condition);
    }
}
