//! The beam of the cycle search ([`super::cycles`]): each level of it keeps only its
//! cheapest paths.

/// Paths kept per level of the search, the cheapest (a beam). In graphs of a thousand
/// nodes and more, a search that starts near a few targets otherwise reaches most nodes
/// within a few levels, each path scanning its node's arcs, and its labels are mostly the
/// prefixes of paths that never close. With the beam the search is cheaper: on 500x100
/// `from-start` swarms (tuning seeds 9000-9005, 4 s each) the surviving value fell from
/// 1431.65 to 1431.34 and 1431.17 in two runs (in total); on random WTA instances of 300 to
/// 500 weapons at mu = 2 and 3 (`random:500:3:1` and five others, kick seeds 1 and 2, 10 s)
/// it stayed at 363.58 (a first version that let ties at the cut crowd out cheaper paths
/// had 363.38 to 363.46; beams of 256 and 512 did about as well as 384, one of 1024
/// nothing). Smaller graphs never fill it.
pub(super) const BEAM: usize = 384;

/// Keeps the `beam` cheapest of a level's paths, by `cost` (ties: the lower end node, its
/// index); `costs` is scratch space.
pub(super) fn keep_cheapest<P>(
    level: &mut [Option<P>],
    beam: usize,
    cost: impl Fn(&P) -> f64,
    costs: &mut Vec<f64>,
) {
    costs.clear();
    costs.extend(level.iter().flatten().map(&cost));
    if costs.len() <= beam {
        return;
    }
    let (_, &mut cut, _) = costs.select_nth_unstable_by(beam - 1, |a, b| a.total_cmp(b));
    // Every path cheaper than the cut stays; the ties at the cut fill the rest in order.
    let mut ties = beam - costs.iter().filter(|c| c.total_cmp(&cut).is_lt()).count();
    for slot in level.iter_mut() {
        let Some(p) = slot else { continue };
        match cost(p).total_cmp(&cut) {
            std::cmp::Ordering::Less => {}
            std::cmp::Ordering::Equal if ties > 0 => ties -= 1,
            _ => *slot = None,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn kept(level: &[Option<f64>]) -> Vec<f64> {
        level.iter().flatten().copied().collect()
    }

    #[test]
    fn the_beam_keeps_the_cheapest_paths_and_the_lower_node_on_ties() {
        let mut scratch = Vec::new();
        let mut level = vec![
            Some(-1.0),
            Some(-3.0),
            None,
            Some(-2.0),
            Some(-3.0),
            Some(-0.5),
        ];
        keep_cheapest(&mut level, 2, |&c| c, &mut scratch);
        let at: Vec<usize> = (0..level.len()).filter(|&x| level[x].is_some()).collect();
        assert_eq!(at, vec![1, 4], "the two paths of cost -3");
        keep_cheapest(&mut level, 3, |&c| c, &mut scratch);
        assert_eq!(kept(&level).len(), 2, "a level within the beam stays");
        let mut level = vec![Some(-1.0), Some(-3.0), Some(-2.0), Some(-3.0), Some(-0.5)];
        keep_cheapest(&mut level, 3, |&c| c, &mut scratch);
        assert_eq!(kept(&level), vec![-3.0, -2.0, -3.0]);
        // Ties at the cut that come first never crowd out a cheaper path after them.
        let mut level = vec![Some(-1.0), Some(-1.0), Some(-2.0)];
        keep_cheapest(&mut level, 2, |&c| c, &mut scratch);
        assert_eq!(kept(&level), vec![-1.0, -2.0]);
    }
}
