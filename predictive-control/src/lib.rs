//! Linear model predictive control of a sampled single-input system
//! `x[k+1] = A x[k] + B u[k]`.
//!
//! At every sample the controller minimises, over the moves `u[0..N]` of a horizon of `N`
//! steps,
//!
//! ```text
//! sum_{k<N} (x[k]' Q x[k] + r u[k]^2) + x[N]' P x[N] + slack_penalty sum_{k=1..N} (s[k] + s[k]^2)
//! subject to |u[k]| <= u_max,  |x[k][i]| <= state_max + s[k],  s[k] >= 0
//! ```
//!
//! with `Q` diagonal, `P` the terminal weight (the discrete Riccati solution, so that without
//! an active constraint the optimum is the LQR sequence `u[k] = -K x[k]`), a hard input bound
//! and a soft bound on one state component. The slack costs both linearly (an exact penalty:
//! with `slack_penalty` large enough a feasible bound is kept exactly) and quadratically (so the
//! QP is strictly convex in the slacks).
//!
//! The QP is condensed (the moves and the slacks are the unknowns, the predicted states are
//! eliminated) and prepared once in [`Mpc::new`]: only its linear cost term and its constraint
//! bounds depend on the state, and a sample writes them into buffers allocated at the start.
//! It is solved by Clarabel, an interior-point solver written in Rust. An interior-point
//! method does not warm-start, so each solve starts from Clarabel's default point: the result
//! is a function of the state alone, which makes a run replay bit for bit.
//!
//! Before any QP, the LQR sequence over the horizon is rolled out: if it keeps every bound it
//! is the optimum (the unconstrained minimiser is feasible), and the move is `-K x` itself.

#![cfg_attr(
    not(test),
    deny(clippy::unwrap_used, clippy::expect_used, clippy::panic)
)]

use clarabel::algebra::CscMatrix;
use clarabel::solver::{
    DefaultSettings, DefaultSolver, IPSolver, SolverStatus, SupportedConeT,
    SupportedConeT::NonnegativeConeT,
};
use nalgebra::{DMatrix, DVector};

/// Clarabel's duality-gap and feasibility tolerances.
pub const QP_TOLERANCE: f64 = 1e-10;

/// The data of the controller, as [`Mpc::new`] takes it.
#[derive(Clone, Debug, PartialEq)]
pub struct Problem {
    /// Sampled model `A` (n x n) and `B` (n x 1), at the prediction period.
    pub a: DMatrix<f64>,
    pub b: DMatrix<f64>,
    /// Diagonal of the stage weight `Q` (n entries, >= 0) and the input weight `r` (> 0).
    pub q: Vec<f64>,
    pub r: f64,
    /// Terminal weight `P` (n x n, symmetric positive semi-definite).
    pub terminal: DMatrix<f64>,
    /// The LQR gain `K` (n entries) of the same weights: `u = -K x` without active constraints.
    pub gain: Vec<f64>,
    /// Steps `N` of the horizon (>= 1).
    pub horizon: usize,
    /// Hard bound `|u| <= u_max`; infinite for none.
    pub u_max: f64,
    /// Index of the state component with the soft bound `|x[i]| <= state_max`.
    pub bounded_state: usize,
    /// The soft bound; infinite for none.
    pub state_max: f64,
    /// Cost of a violation `s` of the soft bound: `slack_penalty (s + s^2)` per step.
    pub slack_penalty: f64,
    /// Interior-point iterations allowed per solve.
    pub max_iterations: u32,
}

/// How the move of a sample was found.
#[derive(Clone, Debug, PartialEq)]
pub enum Status {
    /// The LQR sequence keeps every bound over the horizon: it is the optimum, no QP solved.
    Unconstrained,
    /// The QP was solved to Clarabel's full accuracy.
    Solved,
    /// The QP was not solved (the reason, Clarabel's status or an overflow of the QP data);
    /// the move is the LQR move limited to `+-u_max`.
    Failed(String),
}

/// The move of one sample.
#[derive(Clone, Debug, PartialEq)]
pub struct Move {
    pub u: f64,
    pub status: Status,
    /// Interior-point iterations (0 without a QP).
    pub iterations: u32,
}

/// A prepared controller: the condensed QP and the solver, ready for any state.
pub struct Mpc {
    problem: Problem,
    qp: Option<Qp>,
    /// Rollout buffers of the unconstrained check.
    x: Vec<f64>,
    next: Vec<f64>,
}

/// The condensed QP `min 1/2 z' P z + q' z  s.t.  A z <= b`, `z = [u[0..N], s[1..=N]]`, with
/// `q = q_const + q_of_x x` and `b = b_const + b_of_x x`.
struct Qp {
    p: CscMatrix<f64>,
    a: CscMatrix<f64>,
    p_dense: DMatrix<f64>,
    a_dense: DMatrix<f64>,
    q_const: Vec<f64>,
    q_of_x: DMatrix<f64>,
    b_const: Vec<f64>,
    b_of_x: DMatrix<f64>,
    cones: Vec<SupportedConeT<f64>>,
    settings: DefaultSettings<f64>,
    /// `None` only if Clarabel refused, in a copy, data it had accepted (never seen).
    solver: Option<DefaultSolver<f64>>,
    q: Vec<f64>,
    b: Vec<f64>,
}

impl Mpc {
    /// Checks the data and prepares the QP; an error names the datum at fault and why.
    pub fn new(problem: Problem) -> Result<Mpc, String> {
        check(&problem)?;
        let qp = if problem.u_max.is_finite() || problem.state_max.is_finite() {
            Some(Qp::new(&problem)?)
        } else {
            None
        };
        let n = problem.a.nrows();
        Ok(Mpc {
            problem,
            qp,
            x: vec![0.0; n],
            next: vec![0.0; n],
        })
    }

    pub fn problem(&self) -> &Problem {
        &self.problem
    }

    /// Unknowns (moves and slacks) and inequality rows of the QP (0, 0 without a bound).
    pub fn size(&self) -> (usize, usize) {
        self.qp
            .as_ref()
            .map_or((0, 0), |qp| (qp.a_dense.ncols(), qp.a_dense.nrows()))
    }

    /// The unconstrained law `-K x`.
    pub fn lqr_move(&self, x: &[f64]) -> f64 {
        -self
            .problem
            .gain
            .iter()
            .zip(x)
            .map(|(k, x)| k * x)
            .sum::<f64>()
    }

    /// The first move of the optimal sequence from the state `x`.
    pub fn first_move(&mut self, x: &[f64]) -> Move {
        let lqr = self.lqr_move(x);
        if self.lqr_keeps_the_bounds(x) {
            return Move {
                u: lqr,
                status: Status::Unconstrained,
                iterations: 0,
            };
        }
        let u_max = self.problem.u_max;
        let fallback = |why: String, iterations| Move {
            u: lqr.clamp(-u_max, u_max),
            status: Status::Failed(why),
            iterations,
        };
        let Some(qp) = self.qp.as_mut() else {
            // Without a bound the rollout is always feasible (or the state not finite).
            return fallback("the state is not finite".into(), 0);
        };
        let solver = match qp.set_state(x) {
            Ok(solver) => solver,
            Err(why) => return fallback(why, 0),
        };
        solver.solve();
        let solution = &solver.solution;
        let iterations = solution.iterations;
        match solution.status {
            SolverStatus::Solved if solution.x[0].is_finite() => Move {
                // Interior-point iterates meet the bound to the solver's tolerance.
                u: solution.x[0].clamp(-u_max, u_max),
                status: Status::Solved,
                iterations,
            },
            status => fallback(format!("Clarabel ended with status {status:?}"), iterations),
        }
    }

    /// d u / d x of the last move at the state `x`: `-K` without an active constraint,
    /// else the slope of the QP's solution with its active set held (from the KKT system),
    /// 0 on a bound of u. `None` if the active set is degenerate (the slope is not defined).
    pub fn move_gradient(&self, x: &[f64], last: &Move) -> Option<Vec<f64>> {
        let n = x.len();
        let limited = |u: f64| u.abs() >= self.problem.u_max;
        match (&last.status, &self.qp) {
            (Status::Unconstrained, _) => Some(self.problem.gain.iter().map(|k| -k).collect()),
            (Status::Failed(_), _) if limited(last.u) => Some(vec![0.0; n]),
            (Status::Failed(_), _) => Some(self.problem.gain.iter().map(|k| -k).collect()),
            (Status::Solved, Some(qp)) => qp.first_move_slope(),
            (Status::Solved, None) => None,
        }
    }

    /// Whether the LQR sequence `u[k] = -K x[k]` from `x` keeps every bound over the horizon.
    fn lqr_keeps_the_bounds(&mut self, x: &[f64]) -> bool {
        let p = &self.problem;
        if !x.iter().all(|v| v.is_finite()) {
            return false;
        }
        self.x.copy_from_slice(x);
        for _ in 0..p.horizon {
            let u = -p.gain.iter().zip(&self.x).map(|(k, x)| k * x).sum::<f64>();
            if u.is_nan() || u.abs() > p.u_max {
                return false;
            }
            for (i, next) in self.next.iter_mut().enumerate() {
                *next = p.b[i] * u
                    + (0..self.x.len())
                        .map(|j| p.a[(i, j)] * self.x[j])
                        .sum::<f64>();
            }
            std::mem::swap(&mut self.x, &mut self.next);
            let bounded = self.x[p.bounded_state].abs();
            if bounded.is_nan() || bounded > p.state_max {
                return false;
            }
        }
        true
    }
}

/// A constraint row of the QP while it is assembled: `entries . z <= bound + drift . x`.
type Row = (Vec<(usize, f64)>, f64, Vec<f64>);

impl Qp {
    fn new(p: &Problem) -> Result<Qp, String> {
        let n = p.a.nrows();
        let horizon = p.horizon;
        let soft = p.state_max.is_finite();
        let slacks = if soft { horizon } else { 0 };
        let unknowns = horizon + slacks;
        // Predictions x[k] = phi[k] x + gamma[k] u: phi[k] = A^k, column j of gamma[k] is
        // A^(k-1-j) B for j < k.
        let mut phi = vec![DMatrix::identity(n, n)];
        let mut powers_b = vec![p.b.clone()];
        for k in 1..=horizon {
            phi.push(&p.a * &phi[k - 1]);
            powers_b.push(&p.a * &powers_b[k - 1]);
        }
        let gamma = |k: usize| {
            let mut g = DMatrix::zeros(n, horizon);
            for j in 0..k {
                g.set_column(j, &powers_b[k - 1 - j].column(0));
            }
            g
        };
        let q = DMatrix::from_diagonal(&DVector::from_column_slice(&p.q));
        let mut h = DMatrix::identity(horizon, horizon) * p.r;
        let mut f = DMatrix::zeros(horizon, n);
        let mut gammas = Vec::with_capacity(horizon);
        for (k, phi_k) in phi.iter().enumerate().skip(1) {
            let w = if k == horizon { &p.terminal } else { &q };
            let g = gamma(k);
            let gtw = g.transpose() * w;
            h += &gtw * &g;
            f += &gtw * phi_k;
            gammas.push(g);
        }
        let mut p_dense = DMatrix::zeros(unknowns, unknowns);
        p_dense
            .view_mut((0, 0), (horizon, horizon))
            .copy_from(&(&h + h.transpose()));
        for s in horizon..unknowns {
            p_dense[(s, s)] = 2.0 * p.slack_penalty;
        }
        let mut q_of_x = DMatrix::zeros(unknowns, n);
        q_of_x.view_mut((0, 0), (horizon, n)).copy_from(&(f * 2.0));
        let mut q_const = vec![0.0; unknowns];
        q_const[horizon..].fill(p.slack_penalty);

        // Each row: its nonzero entries (column, value), its constant bound and its slope in x.
        let mut rows: Vec<Row> = Vec::new();
        if p.u_max.is_finite() {
            for j in 0..horizon {
                rows.push((vec![(j, 1.0)], p.u_max, vec![0.0; n]));
                rows.push((vec![(j, -1.0)], p.u_max, vec![0.0; n]));
            }
        }
        if soft {
            let i = p.bounded_state;
            for (k, g) in gammas.iter().enumerate() {
                let slack = horizon + k;
                let along: Vec<(usize, f64)> = (0..horizon).map(|j| (j, g[(i, j)])).collect();
                let drift: Vec<f64> = (0..n).map(|c| phi[k + 1][(i, c)]).collect();
                let mut upper = along.clone();
                upper.push((slack, -1.0));
                rows.push((upper, p.state_max, drift.iter().map(|d| -d).collect()));
                let mut lower: Vec<(usize, f64)> = along.iter().map(|(j, v)| (*j, -v)).collect();
                lower.push((slack, -1.0));
                rows.push((lower, p.state_max, drift));
                rows.push((vec![(slack, -1.0)], 0.0, vec![0.0; n]));
            }
        }
        let m = rows.len();
        let mut a_dense = DMatrix::zeros(m, unknowns);
        let mut b_of_x = DMatrix::zeros(m, n);
        let mut b_const = vec![0.0; m];
        for (r, (entries, bound, drift)) in rows.into_iter().enumerate() {
            for (c, v) in entries {
                a_dense[(r, c)] = v;
            }
            b_const[r] = bound;
            b_of_x.set_row(r, &DVector::from_vec(drift).transpose());
        }
        let data = [p_dense.iter(), a_dense.iter(), b_of_x.iter(), q_of_x.iter()];
        if !data.into_iter().flatten().all(|v| v.is_finite()) {
            return Err(format!(
                "the condensed QP of the horizon of {horizon} steps is not finite (the \
                 predictions overflow): choose a shorter horizon"
            ));
        }
        // Tolerances 100 times tighter than Clarabel's defaults (1e-8): the move then agrees
        // with an exact active-set solution to about 1e-8 V where a bound is active, for one
        // or two more iterations.
        let settings = DefaultSettings {
            verbose: false,
            presolve_enable: false,
            max_iter: p.max_iterations,
            tol_gap_abs: QP_TOLERANCE,
            tol_gap_rel: QP_TOLERANCE,
            tol_feas: QP_TOLERANCE,
            ..DefaultSettings::default()
        };
        let p_csc = csc(&p_dense, true);
        let a_csc = csc(&a_dense, false);
        let cones = vec![NonnegativeConeT(m)];
        let solver = Some(new_solver(&p_csc, &a_csc, &b_const, &cones, &settings)?);
        Ok(Qp {
            p: p_csc,
            a: a_csc,
            p_dense,
            a_dense,
            q: q_const.clone(),
            b: b_const.clone(),
            q_const,
            q_of_x,
            b_const,
            b_of_x,
            cones,
            settings,
            solver,
        })
    }

    /// Writes the state's cost term and bounds into the solver (no allocation).
    fn set_state(&mut self, x: &[f64]) -> Result<&mut DefaultSolver<f64>, String> {
        let affine = |out: &mut [f64], constant: &[f64], slope: &DMatrix<f64>| {
            for (r, out) in out.iter_mut().enumerate() {
                *out = constant[r] + (0..x.len()).map(|c| slope[(r, c)] * x[c]).sum::<f64>();
            }
        };
        affine(&mut self.q, &self.q_const, &self.q_of_x);
        affine(&mut self.b, &self.b_const, &self.b_of_x);
        if !self.q.iter().chain(&self.b).all(|v| v.is_finite()) {
            return Err("the QP data overflow for this state".into());
        }
        let solver = self
            .solver
            .as_mut()
            .ok_or("the solver could not be set up again in this copy of the controller")?;
        solver
            .update_q(&self.q)
            .and_then(|()| solver.update_b(&self.b))
            .map_err(|e| format!("Clarabel refused the data update: {e}"))?;
        Ok(solver)
    }

    /// The slope of the first move in the state with the active set of the last solution held.
    fn first_move_slope(&self) -> Option<Vec<f64>> {
        let solution = &self.solver.as_ref()?.solution;
        let n = self.q_of_x.ncols();
        let unknowns = self.p_dense.nrows();
        // Active: a bound the solution meets (slack at the tolerance) with a positive multiplier.
        let active: Vec<usize> = (0..self.a_dense.nrows())
            .filter(|&r| solution.s[r] <= 1e-7 * (1.0 + self.b[r].abs()) && solution.z[r] > 1e-9)
            .collect();
        let size = unknowns + active.len();
        let mut kkt = DMatrix::zeros(size, size);
        kkt.view_mut((0, 0), (unknowns, unknowns))
            .copy_from(&self.p_dense);
        let mut rhs = DMatrix::zeros(size, n);
        rhs.view_mut((0, 0), (unknowns, n))
            .copy_from(&(-&self.q_of_x));
        for (i, &r) in active.iter().enumerate() {
            for c in 0..unknowns {
                kkt[(unknowns + i, c)] = self.a_dense[(r, c)];
                kkt[(c, unknowns + i)] = self.a_dense[(r, c)];
            }
            for c in 0..n {
                rhs[(unknowns + i, c)] = self.b_of_x[(r, c)];
            }
        }
        let slope = kkt.lu().solve(&rhs)?;
        let row: Vec<f64> = (0..n).map(|c| slope[(0, c)]).collect();
        row.iter().all(|v| v.is_finite()).then_some(row)
    }
}

impl Clone for Qp {
    /// A fresh solver on the same data: a solve depends only on the state (no warm start).
    fn clone(&self) -> Qp {
        let solver = new_solver(&self.p, &self.a, &self.b_const, &self.cones, &self.settings);
        Qp {
            p: self.p.clone(),
            a: self.a.clone(),
            p_dense: self.p_dense.clone(),
            a_dense: self.a_dense.clone(),
            q_const: self.q_const.clone(),
            q_of_x: self.q_of_x.clone(),
            b_const: self.b_const.clone(),
            b_of_x: self.b_of_x.clone(),
            cones: self.cones.clone(),
            settings: self.settings.clone(),
            solver: solver.ok(),
            q: self.q.clone(),
            b: self.b.clone(),
        }
    }
}

/// The solver on `P`, `A` and the state-free bounds, with a zero linear term: the problem's
/// scaling then depends on the fixed data only, never on the state a copy was made at.
fn new_solver(
    p: &CscMatrix<f64>,
    a: &CscMatrix<f64>,
    b: &[f64],
    cones: &[SupportedConeT<f64>],
    settings: &DefaultSettings<f64>,
) -> Result<DefaultSolver<f64>, String> {
    let q = vec![0.0; p.n];
    DefaultSolver::new(p, &q, a, b, cones, settings.clone())
        .map_err(|e| format!("Clarabel refused the QP: {e}"))
}

impl Clone for Mpc {
    fn clone(&self) -> Mpc {
        Mpc {
            problem: self.problem.clone(),
            qp: self.qp.clone(),
            x: self.x.clone(),
            next: self.next.clone(),
        }
    }
}

impl PartialEq for Mpc {
    /// Two controllers are equal when their data are (the solver follows from them).
    fn eq(&self, other: &Mpc) -> bool {
        self.problem == other.problem
    }
}

impl std::fmt::Debug for Mpc {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let (unknowns, rows) = self.size();
        f.debug_struct("Mpc")
            .field("horizon", &self.problem.horizon)
            .field("u_max", &self.problem.u_max)
            .field("state_max", &self.problem.state_max)
            .field("qp_unknowns", &unknowns)
            .field("qp_rows", &rows)
            .finish()
    }
}

/// Compressed sparse columns of the nonzero entries (of the upper triangle if `upper`).
fn csc(dense: &DMatrix<f64>, upper: bool) -> CscMatrix<f64> {
    let (m, n) = dense.shape();
    let mut colptr = vec![0];
    let mut rowval = Vec::new();
    let mut nzval = Vec::new();
    for c in 0..n {
        let rows = if upper { 0..(c + 1).min(m) } else { 0..m };
        for r in rows {
            if dense[(r, c)] != 0.0 {
                rowval.push(r);
                nzval.push(dense[(r, c)]);
            }
        }
        colptr.push(rowval.len());
    }
    CscMatrix::new(m, n, colptr, rowval, nzval)
}

/// The data's sizes, signs and finiteness.
fn check(p: &Problem) -> Result<(), String> {
    let n = p.a.nrows();
    if p.a.ncols() != n
        || p.b.shape() != (n, 1)
        || p.q.len() != n
        || p.gain.len() != n
        || p.terminal.shape() != (n, n)
        || p.bounded_state >= n
    {
        return Err("the MPC data do not have matching sizes".into());
    }
    if p.horizon == 0 {
        return Err("the horizon must be at least 1 step".into());
    }
    if p.u_max.is_nan() || p.u_max <= 0.0 {
        return Err(format!("u_max = {} must be positive", p.u_max));
    }
    if p.state_max.is_nan() || p.state_max <= 0.0 {
        return Err(format!("the state bound {} must be positive", p.state_max));
    }
    if !(p.slack_penalty.is_finite() && p.slack_penalty > 0.0) {
        return Err(format!(
            "slack_penalty = {} must be positive and finite",
            p.slack_penalty
        ));
    }
    if p.max_iterations == 0 {
        return Err("the QP needs at least 1 iteration".into());
    }
    let finite =
        p.a.iter()
            .chain(p.b.iter())
            .chain(&p.q)
            .chain(p.terminal.iter())
            .chain(&p.gain)
            .chain([&p.r])
            .all(|v| v.is_finite());
    if !finite {
        return Err("the MPC model, weights or gain are not finite".into());
    }
    Ok(())
}

#[cfg(test)]
mod tests;
