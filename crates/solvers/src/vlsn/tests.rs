use super::*;
use crate::{Greedy, Solver};
use uav_model::generator::{GeneratorConfig, generate};
use uav_model::{check, effectiveness};

#[test]
fn improves_greedy_and_stays_feasible() {
    for seed in 0..6 {
        let s = generate(&GeneratorConfig::paper(20, 6), seed);
        let start = Greedy.solve(&s, seed).unwrap();
        let better = search(&s, &start, Duration::from_secs(5), seed);
        assert!(check(&s, &better).is_ok());
        assert!(effectiveness(&s, &better) >= effectiveness(&s, &start));
    }
}

/// A ring of ten UAVs, one attack each, each on its own target (p = 0.5) and a little better
/// on the next one (p = 0.52), zero elsewhere. The only improving move is the whole ring's
/// cyclic transfer: a relocation, a swap, an ejection chain or a shorter cycle leaves a target
/// bare and loses more than it gains. So the improvement graph must close cycles of ten.
#[test]
fn finds_the_cyclic_transfer_through_a_ring_of_ten_uavs() {
    let (n, own, next) = (10, 0.5, 0.52);
    let p = (0..n)
        .map(|i| {
            (0..n)
                .map(|j| match j {
                    _ if j == i => own,
                    _ if j == (i + 1) % n => next,
                    _ => 0.0,
                })
                .collect()
        })
        .collect();
    let s = uav_model::io::wta_scenario("ring", vec![1.0; n], p, 1).unwrap();
    let tables = Tables::new(&s);
    let mut st = State::new(
        &s,
        &tables,
        &Solution::new((0..n).map(|i| vec![i]).collect()),
    );
    let before = st.surviving();
    assert!(!local::relocate_pass(&mut st, 1e-12) && !local::swap_pass(&mut st, 1e-12));
    let touched =
        cycles::improve_by_cycle(&mut st, None, &mut Reach::new(n), 1e-12, None).expect("the ring");
    assert_eq!(
        st.plans,
        (0..n).map(|i| vec![(i + 1) % n]).collect::<Vec<_>>()
    );
    assert!((before - st.surviving() - n as f64 * (next - own)).abs() < 1e-9);
    assert!((0..n).all(|j| touched.contains(&j)));
}

/// Chains at a fixed kick count: the same solution on every run, feasible, and never worse
/// than the first chain alone, which is the single search.
#[test]
fn chains_are_reproducible_and_never_worse_than_the_single_search() {
    let mut rng = <rand_chacha::ChaCha8Rng as rand::SeedableRng>::seed_from_u64(7);
    let s = uav_model::generator::random_wta("random:40:3:7", 40, 3, &mut rng);
    let start = Greedy.solve(&s, 0).unwrap();
    let budget = Duration::from_secs(600);
    let single = search_kicks(&s, &start, budget, Some(60), 3);
    let (chains, work) = search_chains(&s, &start, budget, Some(60), 3, 3);
    // Three chains of 60 kicks, each stopped by its kick limit, not by the clock.
    assert_eq!(
        work,
        SearchWork {
            kicks: 180,
            timed_out: false
        }
    );
    assert!(check(&s, &chains).is_ok());
    assert!(effectiveness(&s, &chains) >= effectiveness(&s, &single));
    assert_eq!(chains, search_chains(&s, &start, budget, Some(60), 3, 3).0);
    assert_eq!(single, search_chains(&s, &start, budget, Some(60), 3, 1).0);
}

/// The work a search reports: one that runs out of kicks to try ends on its own, past every
/// restart's stale-kick limit; one with no time left is stopped by its clock before any kick.
#[test]
fn the_search_says_how_much_it_did_and_whether_its_clock_stopped_it() {
    let s = generate(&GeneratorConfig::paper(5, 3), 2);
    let start = Greedy.solve(&s, 0).unwrap();
    let slots: usize = s.uavs.iter().map(|u| u.attacks as usize).sum();
    let stale_limit = (STALE_KICKS_PER_SLOT * slots).max(MIN_STALE_KICKS) as u64;
    let (_, done) = search_with_work(&s, &start, Duration::from_secs(600), None, 1);
    assert!(!done.timed_out);
    assert!(
        done.kicks >= (RESTARTS as u64 + 1) * stale_limit,
        "{done:?}"
    );
    let (same, cut) = search_with_work(&s, &start, Duration::ZERO, None, 1);
    assert_eq!(
        cut,
        SearchWork {
            kicks: 0,
            timed_out: true
        }
    );
    assert!(check(&s, &same).is_ok());
}

/// A search with a goal stops once its best solution meets it: at once where the start's
/// descent already does, and no later than the plain search where the goal is that search's
/// own result.
#[test]
fn the_search_stops_at_its_goal() {
    let s = generate(&GeneratorConfig::paper(5, 3), 2);
    let start = Greedy.solve(&s, 0).unwrap();
    let total: f64 = s.targets.iter().map(|t| t.value).sum();
    let left = |sol: &Solution| total - effectiveness(&s, sol);
    let budget = Duration::from_secs(600);
    let (plain, work) = search_with_work(&s, &start, budget, None, 1);
    let (met, met_work) = search_until(&s, &start, budget, None, 1, left(&plain));
    assert!(left(&met) <= left(&plain) + 1e-9 * total);
    assert!(
        met_work.kicks <= work.kicks,
        "{met_work:?} against {work:?}"
    );
    let (_, at_once) = search_until(&s, &start, budget, None, 1, left(&start));
    assert_eq!(at_once.kicks, 0);
}
