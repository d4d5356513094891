use super::*;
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
