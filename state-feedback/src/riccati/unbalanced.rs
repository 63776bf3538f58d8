//! Weights too unbalanced for the direct solvers: a neighbouring problem solved
//! first, then Newton steps in gain form, in coordinates that make the gain's
//! columns alike.

use nalgebra::DMatrix;

use super::*;

/// The exponents `j` of the neighbouring problems `R' = 4^j R` tried, nearest first:
/// 1, -1, 2, -2, ... 40, -40.
pub(super) fn neighbour_exponents() -> impl Iterator<Item = i32> {
    (1..=40).flat_map(|k| [k, -k])
}

/// The solution of `p` by continuation from a neighbouring problem (the same A, B and Q, with
/// R scaled by a power of 4), for weights so unbalanced (very cheap or very expensive
/// control) that the sign function or the doubling iteration fails on `p` itself.
///
/// The nearest neighbour the direct solvers can solve gives a gain; it is carried back to R
/// by Newton's method in gain form (Kleinman 1968, Hewer 1971) through the problems in
/// between, a factor of 4 in R at a time, so each Newton run starts near its solution. Any
/// LQR gain stabilizes (A, B), and Newton's method converges monotonically to the
/// stabilizing solution from any stabilizing gain; it needs neither the Hamiltonian nor
/// `B R^-1 B'`, which are what the imbalance spoils (in discrete time X stays bounded as
/// R -> 0, the gain tending to the minimum-energy deadbeat gain, so a tiny R is harmless).
pub(super) fn from_a_neighbour(p: &Problem) -> Result<RiccatiSolution, DesignError> {
    if p.n > KRONECKER_MAX_N {
        return Err(DesignError::NotConverged {
            what: "Riccati (no Newton steps for n > 24)",
            iterations: 0,
        });
    }
    let with_r_times = |j: i32| {
        let ratio = 4f64.powi(j);
        Problem::new(&p.a, &p.b, &p.q, &(&p.r * ratio), p.discrete)
    };
    let (start, solution) = neighbour_exponents()
        .find_map(|j| {
            let neighbour = with_r_times(j).ok()?;
            let solution = if p.discrete {
                dare_solve(&neighbour)
            } else {
                care_solve(&neighbour, &hamiltonian(&neighbour))
            };
            Some((j, solution.ok()?))
        })
        .ok_or(DesignError::NotConverged {
            what: "Riccati (no neighbouring problem solved)",
            iterations: neighbour_exponents().count(),
        })?;
    let mut k = solution.k;
    let mut x = DMatrix::zeros(p.n, p.n);
    let step = if start > 0 { -1 } else { 1 };
    let mut j = start;
    while j != 0 {
        j += step;
        let stage = if j == 0 { None } else { Some(with_r_times(j)?) };
        (x, k) = newton_in_gain_form(stage.as_ref().unwrap_or(p), k)?;
    }
    // Not `refine`: its correction-form steps would move a converged gain along the flat
    // directions of the cost (Ts = 2 s), away from the cheap-control limit.
    let residual = residual(p, &x)?;
    optimal(p, x, residual)
}

/// Newton's method from a stabilizing gain K: X of the cost of `u = -K x`, from
/// `F'X + XF = -(Q + K'RK)` (continuous) or `X - F'XF = Q + K'RK` (discrete) with
/// `F = A - B K`, then the gain of that X, until the gain no longer changes; returns X and
/// its gain.
pub(super) fn newton_in_gain_form(
    p: &Problem,
    k0: DMatrix<f64>,
) -> Result<(DMatrix<f64>, DMatrix<f64>), DesignError> {
    let mut k = k0;
    let mut previous = f64::INFINITY;
    for _ in 0..MAX_ITER {
        let cost = symmetrized(&(&p.q + k.transpose() * &p.r * &k));
        let d = column_scaling(&k);
        let x = cost_of_gain(p, &k, &cost, d.as_deref())?;
        let k_new = residual(p, &x)?.2;
        let change = match &d {
            Some(d) => gain_change(&scaled_columns(&k, d), &scaled_columns(&k_new, d)),
            None => gain_change(&k, &k_new),
        };
        if change.is_nan() {
            return Err(DesignError::NotOptimal { change });
        }
        // Converged, or down to the rounding noise of the step (no longer contracting).
        if change <= OPTIMAL_GAIN_CHANGE || (change < 1e-8 && change >= previous) {
            return Ok((x, k_new));
        }
        previous = change;
        k = k_new;
    }
    Err(DesignError::NotConverged {
        what: "Riccati (Newton from a stabilizing gain)",
        iterations: MAX_ITER,
    })
}

/// X of the cost of the gain K, the closed loop being `F = A - B K` and the weight
/// `C = Q + K'RK`: `F'X + XF = -C` (continuous) or `X - F'XF = C` (discrete, solved from
/// `F - I = (A - I) - B K`, which keeps the digits of the slow modes), in the coordinates
/// `x = D z` when a scaling D is given (`D^-1 F D` and `D C D`, then `X = D^-1 X_z D^-1`; D is
/// made of powers of 2, so the change of coordinates itself is exact).
pub(super) fn cost_of_gain(
    p: &Problem,
    k: &DMatrix<f64>,
    cost: &DMatrix<f64>,
    d: Option<&[f64]>,
) -> Result<DMatrix<f64>, DesignError> {
    let f = if p.discrete {
        &p.a - DMatrix::<f64>::identity(p.n, p.n) - &p.b * k
    } else {
        &p.a - &p.b * k
    };
    let solve = |f: &DMatrix<f64>, c: &DMatrix<f64>| {
        if p.discrete {
            solve_stein_near_identity(f, c)
        } else {
            solve_lyapunov(f, &(-c))
        }
    };
    let Some(d) = d else {
        return Ok(symmetrized(&solve(&f, cost)?));
    };
    let f_z = DMatrix::from_fn(p.n, p.n, |i, j| f[(i, j)] * d[j] / d[i]);
    let cost_z = DMatrix::from_fn(p.n, p.n, |i, j| cost[(i, j)] * d[i] * d[j]);
    if f_z.iter().chain(cost_z.iter()).any(|v| !v.is_finite()) {
        return Err(DesignError::Overflow {
            what: "the Newton step in scaled coordinates",
        });
    }
    let x_z = solve(&f_z, &cost_z)?;
    Ok(symmetrized(&DMatrix::from_fn(p.n, p.n, |i, j| {
        x_z[(i, j)] / d[i] / d[j]
    })))
}

/// For a gain whose columns differ in size by more than [`SPREAD_GAIN`], the scaling of the
/// state coordinates that makes them alike: `d_j`, the power of 2 nearest
/// `||K|| / ||K e_j||` (at least 1, at most [`MAX_STATE_SCALING`]). None for any other gain.
pub(super) fn column_scaling(k: &DMatrix<f64>) -> Option<Vec<f64>> {
    let size = k.norm();
    if !(size.is_finite() && size > 0.0) {
        return None;
    }
    let ratios: Vec<f64> = k
        .column_iter()
        .map(|c| (size / c.norm()).clamp(1.0, MAX_STATE_SCALING))
        .collect();
    if ratios.iter().all(|&r| r <= SPREAD_GAIN) {
        return None;
    }
    Some(ratios.into_iter().map(power_of_two_near).collect())
}

/// `K D`: the gain in the coordinates `x = D z`.
pub(super) fn scaled_columns(k: &DMatrix<f64>, d: &[f64]) -> DMatrix<f64> {
    DMatrix::from_fn(k.nrows(), k.ncols(), |i, j| k[(i, j)] * d[j])
}

/// The residual of either equation, its relative size and the gain of X.
pub(super) fn residual(
    p: &Problem,
    x: &DMatrix<f64>,
) -> Result<(DMatrix<f64>, f64, DMatrix<f64>), DesignError> {
    if p.discrete {
        dare_residual(p, x)
    } else {
        Ok(care_residual(p, x))
    }
}

/// The Newton step in correction form for either equation (see `care_solve`, `dare_solve`).
pub(super) fn newton_correction(
    p: &Problem,
    k: &DMatrix<f64>,
    res: &DMatrix<f64>,
) -> Result<DMatrix<f64>, DesignError> {
    let f = &p.a - &p.b * k;
    if p.discrete {
        solve_stein(&f, res)
    } else {
        solve_lyapunov(&f, &(-res))
    }
}

// ---------------------------------------------------------------------------------------------
// python-control style wrappers
// ---------------------------------------------------------------------------------------------
