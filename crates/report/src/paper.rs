//! The paper's Table 5 (docs/model.md §7): mean, std over 20 instances and time per method and scale.

/// One cell of the table: (method, mean, std, seconds).
type Cell = (&'static str, f64, f64, f64);

/// (scale, the five methods' cells).
pub const TABLE5: &[(&str, [Cell; 5])] = &[
    (
        "50x10",
        [
            ("rl-greedy", 520.86, 4.26, 1.09),
            ("rl-sample-5", 526.85, 4.72, 5.37),
            ("rl-sample-10", 528.16, 3.97, 10.75),
            ("ga", 514.92, 9.06, 5.47),
            ("rsa", 502.76, 10.20, 4.60e-3),
        ],
    ),
    (
        "20x10",
        [
            ("rl-greedy", 338.80, 10.47, 0.25),
            ("rl-sample-5", 345.22, 6.86, 1.22),
            ("rl-sample-10", 352.08, 5.80, 2.42),
            ("ga", 332.87, 11.61, 2.24),
            ("rsa", 304.90, 22.17, 2.00e-3),
        ],
    ),
    (
        "10x10",
        [
            ("rl-greedy", 208.15, 11.74, 0.11),
            ("rl-sample-5", 222.23, 6.95, 0.44),
            ("rl-sample-10", 226.61, 7.79, 0.88),
            ("ga", 206.88, 10.84, 1.15),
            ("rsa", 184.98, 23.61, 1.00e-3),
        ],
    ),
    (
        "50x6",
        [
            ("rl-greedy", 334.42, 1.64, 0.76),
            ("rl-sample-5", 337.81, 1.21, 3.76),
            ("rl-sample-10", 338.12, 1.34, 7.50),
            ("ga", 336.25, 2.16, 4.31),
            ("rsa", 332.84, 5.03, 3.50e-3),
        ],
    ),
    (
        "20x6",
        [
            ("rl-greedy", 257.77, 5.58, 0.18),
            ("rl-sample-5", 264.86, 4.97, 0.92),
            ("rl-sample-10", 267.68, 4.43, 1.86),
            ("ga", 260.52, 4.53, 1.73),
            ("rsa", 245.58, 9.91, 1.40e-3),
        ],
    ),
    (
        "10x6",
        [
            ("rl-greedy", 177.31, 10.84, 0.08),
            ("rl-sample-5", 182.58, 7.23, 0.37),
            ("rl-sample-10", 184.48, 6.74, 0.74),
            ("ga", 183.37, 8.92, 0.89),
            ("rsa", 164.26, 14.00, 1.00e-3),
        ],
    ),
    (
        "30x3",
        [
            ("rl-greedy", 146.27, 0.73, 0.27),
            ("rl-sample-5", 147.75, 0.30, 1.32),
            ("rl-sample-10", 147.77, 0.33, 2.63),
            ("ga", 147.62, 0.48, 2.15),
            ("rsa", 146.55, 1.21, 1.55e-3),
        ],
    ),
    (
        "20x3",
        [
            ("rl-greedy", 139.15, 1.89, 0.17),
            ("rl-sample-5", 139.82, 1.33, 0.76),
            ("rl-sample-10", 140.54, 1.38, 1.55),
            ("ga", 140.71, 1.02, 1.45),
            ("rsa", 136.66, 2.72, 1.10e-3),
        ],
    ),
    (
        "10x3",
        [
            ("rl-greedy", 110.72, 3.68, 0.08),
            ("rl-sample-5", 112.17, 3.21, 0.31),
            ("rl-sample-10", 112.61, 3.03, 0.64),
            ("ga", 113.54, 4.34, 0.73),
            ("rsa", 106.91, 7.93, 1.00e-3),
        ],
    ),
];

/// The paper's (mean, std, seconds) for a method at a scale, if it reports one. A method
/// label with its policy in brackets (`rl-greedy [10x3]`) reads as the method.
pub fn lookup(scale: &str, method: &str) -> Option<(f64, f64, f64)> {
    let method = method.split(" [").next().unwrap_or(method);
    TABLE5
        .iter()
        .find(|(s, _)| *s == scale)?
        .1
        .iter()
        .find(|(m, ..)| *m == method)
        .map(|&(_, mean, std, secs)| (mean, std, secs))
}
