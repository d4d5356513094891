//! The tangent cuts that bound each target's chance of destruction 1 - e^L from above: the
//! starting grid, and the cuts added at a solution's L.

use highs::Col;

/// How far the starting tangents may lie above 1 - e^L, per unit of a target's value, by
/// default.
///
/// Each outer iteration re-solves the whole MILP, so the starting tangents decide most of
/// the solve time: too few and the MILP spends iterations on the room between them, too many
/// and every LP grows. On random WTA instances like the public ones (`random:W:MU:SEED` of
/// the `wta_search` example), 1e-3 (25 tangents) proved `random:100:1:1` in 41 s,
/// `random:100:2:1` in 122 s and `random:150:1:1` in 146 s, against 97, 171 and 249 s with 12
/// hand-placed tangents; 2e-3 (18 tangents) took 68 s, 3e-4 (43) 57 s and 1e-4 (74) 74 s on
/// the first. Where every target takes several attacks (mu = 3) the extra rows cost more than
/// they save: `random:100:3:1` took 401 s against 272 s with the 12. Neither tangents around
/// each target's incumbent L nor a window of the grid around it helped.
///
/// A setting ([`super::ExactConfig::tangent_error`], `exact_tangent_error` in experiment files).
/// Before solves were stopped at [`super::SOLVE_SHARE`], a finer grid was what helped where the
/// first solve could not end in the limit (500x100, tuning seed 9000, 200 s: bound gap
/// 2.3e-4 at 1e-3, 4.2e-5 at 1e-4; 200x40 `from-start`, 300 s: 2.6e-5 and 1.1e-5), and it
/// slowed the proofs that do end (200x40 `sequential`: 3e-4 not proven in 215 s, 1e-3 in
/// 134 s). Stopped solves do better there with the default (1.3e-5 and 4.9e-6).
pub const DEFAULT_TANGENT_ERROR: f64 = 1e-3;

/// Whether `error` is a tangent error the solver takes: in (0, 1), where the grid is finite
/// and more than one tangent.
pub fn tangent_error_in_range(error: f64) -> bool {
    error > 0.0 && error < 1.0
}

/// Starting tangents from L = 0 down to where 1 - e^L is within `error` of 1, spaced so that
/// between two of them the cut lies at most `error` above the curve: two tangents h apart at
/// a and a - h meet at most e^a h^2 / 8 above it.
pub(super) fn initial_tangents(error: f64) -> Vec<f64> {
    debug_assert!(tangent_error_in_range(error), "checked by `solve`");
    let mut points = vec![0.0];
    let mut t: f64 = 0.0;
    while t.exp() > error {
        t -= (8.0 * error * (-t).exp()).sqrt();
        points.push(t);
    }
    points
}

/// The right-hand side of the tangent at t: z + e^t L <= 1 - e^t + t e^t.
fn tangent_rhs(t: f64) -> f64 {
    1.0 - t.exp() + t * t.exp()
}

/// The tangent at `t` of a target's z <= 1 - e^L (its columns `z` and `l`) as a row, its
/// upper bound and its terms, unless one at the same point is among its `points` (else `t`
/// joins them).
pub(super) fn new_tangent(
    (z, l): (Col, Col),
    points: &mut Vec<f64>,
    t: f64,
) -> Option<(f64, [(Col, f64); 2])> {
    if points.iter().any(|&p| (p - t).abs() <= 1e-12) {
        return None;
    }
    points.push(t);
    Some((tangent_rhs(t), [(z, 1.0), (l, t.exp())]))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn starting_tangents_stay_within_their_error_of_the_curve() {
        for error in [DEFAULT_TANGENT_ERROR, 1e-4, 0.3] {
            tangents_within(error);
        }
        assert_eq!(initial_tangents(DEFAULT_TANGENT_ERROR).len(), 25);
        assert_eq!(initial_tangents(1e-4).len(), 74);
    }

    fn tangents_within(error: f64) {
        let grid = initial_tangents(error);
        assert_eq!(grid[0], 0.0);
        assert!(grid.windows(2).all(|w| w[1] < w[0]));
        assert!(grid.last().unwrap().exp() <= error);
        // The cuts' minimum, sampled over the covered range, never exceeds the curve by more.
        let cut = |l: f64| {
            grid.iter()
                .map(|&t| tangent_rhs(t) - t.exp() * l)
                .fold(f64::INFINITY, f64::min)
        };
        let low = *grid.last().unwrap();
        for k in 0..=10_000 {
            let l = low * k as f64 / 10_000.0;
            let above = cut(l) - (1.0 - l.exp());
            assert!((-1e-12..=error + 1e-12).contains(&above), "{l}: {above}");
        }
    }
}
