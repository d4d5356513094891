//! Flight legs: how far a UAV flies to bring a target within range, and where it ends.
//!
//! The simulator and the feasibility check both go through [`leg`], so they agree to the bit.

use crate::DistanceModel;

/// A point in the plane, km.
pub type Point = [f64; 2];

#[inline]
pub fn distance(a: Point, b: Point) -> f64 {
    let (dx, dy) = (a[0] - b[0], a[1] - b[1]);
    (dx * dx + dy * dy).sqrt()
}

/// One task's flight: from `pos` toward `target` until it is within `range` (docs/model.md §1).
///
/// Returns the distance flown and the position after the leg. Under
/// [`DistanceModel::FromStart`] the caller passes the start position every time and
/// ignores the returned position (the UAV never moves).
#[inline]
pub fn leg(pos: Point, target: Point, range: f64) -> (f64, Point) {
    let gap = distance(pos, target);
    let d = gap - range;
    if d <= 0.0 {
        return (0.0, pos);
    }
    let f = d / gap;
    (
        d,
        [
            pos[0] + (target[0] - pos[0]) * f,
            pos[1] + (target[1] - pos[1]) * f,
        ],
    )
}

/// Position after a leg, under a distance model: the UAV moves only under `Sequential`.
#[inline]
pub fn after_leg(model: DistanceModel, start: Point, moved: Point) -> Point {
    match model {
        DistanceModel::Sequential => moved,
        DistanceModel::FromStart => start,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn leg_stops_exactly_at_range() {
        let (d, end) = leg([0.0, 0.0], [10.0, 0.0], 4.0);
        assert_eq!(d, 6.0);
        assert_eq!(end, [6.0, 0.0]);
        assert!((distance(end, [10.0, 0.0]) - 4.0).abs() < 1e-12);
    }

    #[test]
    fn leg_within_range_costs_nothing() {
        let (d, end) = leg([1.0, 1.0], [2.0, 2.0], 5.0);
        assert_eq!(d, 0.0);
        assert_eq!(end, [1.0, 1.0]);
    }
}
