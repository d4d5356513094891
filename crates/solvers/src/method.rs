//! Method names, parsed once into a [`Method`] that knows what it reads and how it is built.
//!
//! A name is a base method, optionally followed by `+polish` (the local search of
//! [`crate::polish`] after it): a classical solver of the [`REGISTRY`] (`rsa`, `greedy`,
//! `ga`, `exact`), or an RL decoder of a trained policy (`rl-greedy`, `rl-sample-K`). This
//! crate knows the RL decoders only by name: the policy crate builds them, through
//! [`BuildRl`]. The command line, the experiment grids and the reports take a `Method`, never
//! the string.
//!
//! Adding a solver: its file in this crate, and one [`Classical`] line in [`REGISTRY`].

use std::fmt;
use std::str::FromStr;

use crate::{Exact, Ga, Greedy, MultiStartGreedy, Polished, Rsa, Solver, SolverOptions, Vlsn};

/// A parameter of the solve grid that some methods read. A job's identity holds the values
/// of the parameters its method reads, and only those: a parameter a method ignores never
/// makes a job of its own.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum Param {
    /// GA generations.
    Generations,
    /// GA population.
    Population,
    /// The named policy of an RL decoder.
    Policy,
    /// The exact solver's time limit, s.
    ExactSeconds,
    /// The exact solver's gap on the surviving value (the WTA convention).
    ExactSurvivingGap,
    /// The error of the exact solver's starting tangents, per unit of a target's value.
    ExactTangentError,
    /// The time budget of the neighbourhood search (`vlsn`) and of `+polish`, s.
    SearchSeconds,
}

impl Param {
    pub const ALL: [Param; 7] = [
        Param::Generations,
        Param::Population,
        Param::Policy,
        Param::ExactSeconds,
        Param::ExactSurvivingGap,
        Param::ExactTangentError,
        Param::SearchSeconds,
    ];

    /// The key in experiment files.
    pub fn key(self) -> &'static str {
        match self {
            Param::Generations => "generations",
            Param::Population => "population",
            Param::Policy => "policy",
            Param::ExactSeconds => "exact_seconds",
            Param::ExactSurvivingGap => "exact_surviving_gap",
            Param::ExactTangentError => "exact_tangent_error",
            Param::SearchSeconds => "search_seconds",
        }
    }
}

/// A classical method of the registry.
pub struct Classical {
    pub name: &'static str,
    /// The grid parameters it reads.
    pub reads: &'static [Param],
    /// Proves its solution optimal (or bounds it): the others' gaps are measured against it.
    pub proves_optimum: bool,
    pub build: fn(&SolverOptions) -> Box<dyn Solver>,
}

impl fmt::Debug for Classical {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name)
    }
}

/// Every classical method. One line per method.
pub const REGISTRY: &[Classical] = &[
    Classical {
        name: "rsa",
        reads: &[],
        proves_optimum: false,
        build: |_| Box::new(Rsa),
    },
    Classical {
        name: "greedy",
        reads: &[],
        proves_optimum: false,
        build: |_| Box::new(Greedy),
    },
    Classical {
        name: "greedy-multistart",
        reads: &[],
        proves_optimum: false,
        build: |_| Box::new(MultiStartGreedy),
    },
    Classical {
        name: "ga",
        reads: &[Param::Generations, Param::Population],
        proves_optimum: false,
        build: |o| Box::new(Ga::new(o.ga.clone())),
    },
    Classical {
        name: "vlsn",
        reads: &[Param::SearchSeconds],
        proves_optimum: false,
        build: |o| {
            Box::new(Vlsn {
                budget: o.polish_budget,
                chains: o.search_chains,
            })
        },
    },
    Classical {
        name: "exact",
        reads: &[
            Param::ExactSeconds,
            Param::ExactSurvivingGap,
            Param::ExactTangentError,
        ],
        proves_optimum: true,
        build: |o| {
            Box::new(Exact {
                config: o.exact.clone(),
            })
        },
    },
];

/// The names of the classical methods, in registry order.
pub fn classical_names() -> Vec<&'static str> {
    REGISTRY.iter().map(|c| c.name).collect()
}

/// How an RL decoder picks each step's pair (Sec. 3.3).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Decoding {
    /// The most probable pair: `rl-greedy`.
    Greedy,
    /// K sampled rollouts, the best kept: `rl-sample-K`.
    Sample(usize),
    /// Greedy rollouts from K distinct first pairs, the policy's K most probable feasible
    /// ones (all of them where fewer are feasible), the best kept: `rl-multistart-K`
    /// (POMO's multiple starts, Kwon et al. 2020).
    MultiStart(usize),
    /// Greedy rollouts in K of the eight symmetric views of the instance (reflections and
    /// quarter turns of the plane, which keep every distance), the best kept:
    /// `rl-augment-K` (POMO's instance augmentation; at most 8).
    Augment(usize),
}

impl Decoding {
    /// Rollouts played per instance.
    pub fn rollouts(self) -> usize {
        match self {
            Decoding::Greedy => 1,
            Decoding::Sample(k) | Decoding::MultiStart(k) => k.max(1),
            Decoding::Augment(k) => k.clamp(1, VIEWS),
        }
    }
}

/// The symmetric views of an instance `rl-augment` decodes in (and K of a bare
/// `rl-augment`): the eight symmetries of the square.
pub const VIEWS: usize = 8;

/// K of a bare `rl-multistart`: as many rollouts as `rl-sample-16`.
pub const DEFAULT_STARTS: usize = 16;

/// K of a bare `rl-sample` where nothing else says (the paper's larger K).
pub const DEFAULT_SAMPLES: usize = 10;

/// What a method is before any `+polish`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Base {
    Classical(&'static Classical),
    Rl(Decoding),
}

impl PartialEq for Classical {
    fn eq(&self, other: &Self) -> bool {
        self.name == other.name
    }
}
impl Eq for Classical {}

/// A method: a base method, and whether the local search follows it.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Method {
    pub base: Base,
    pub polish: bool,
}

/// A method name nothing knows.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("unknown method `{name}` (known: {known})", known = Method::known())]
pub struct UnknownMethod {
    pub name: String,
}

/// A method that could not be built.
#[derive(Debug, thiserror::Error)]
#[error("{method}: {message}")]
pub struct BuildError {
    pub method: String,
    pub message: String,
}

/// Builds the RL decoders: the policy crate implements it over a checkpoint.
pub trait BuildRl {
    fn build_rl(&self, decoding: Decoding) -> Result<Box<dyn Solver>, BuildError>;
}

/// For callers without a policy: an RL method is an error.
pub struct NoPolicy;

impl BuildRl for NoPolicy {
    fn build_rl(&self, decoding: Decoding) -> Result<Box<dyn Solver>, BuildError> {
        Err(BuildError {
            method: Method::rl(decoding).name(),
            message: "an RL method needs a trained policy".into(),
        })
    }
}

impl Method {
    /// The classical method called `name`, unpolished.
    pub fn classical(name: &str) -> Option<Method> {
        REGISTRY.iter().find(|c| c.name == name).map(|c| Method {
            base: Base::Classical(c),
            polish: false,
        })
    }

    pub fn rl(decoding: Decoding) -> Method {
        Method {
            base: Base::Rl(decoding),
            polish: false,
        }
    }

    /// Parses a name; a bare `rl-sample` takes K = `samples`.
    pub fn parse_with(name: &str, samples: usize) -> Result<Method, UnknownMethod> {
        let unknown = || UnknownMethod {
            name: name.to_string(),
        };
        let (base, polish) = match name.strip_suffix("+polish") {
            Some(inner) => (inner, true),
            None => (name, false),
        };
        let base = if let Some(m) = Method::classical(base) {
            m.base
        } else if base == "rl-greedy" {
            Base::Rl(Decoding::Greedy)
        } else if base == "rl-sample" {
            Base::Rl(Decoding::Sample(samples.max(1)))
        } else if base == "rl-multistart" {
            Base::Rl(Decoding::MultiStart(DEFAULT_STARTS))
        } else if base == "rl-augment" {
            Base::Rl(Decoding::Augment(VIEWS))
        } else {
            let k = |prefix: &str| {
                base.strip_prefix(prefix)
                    .and_then(|k| k.parse::<usize>().ok())
                    .filter(|&k| k > 0)
            };
            match (k("rl-sample-"), k("rl-multistart-"), k("rl-augment-")) {
                (Some(k), _, _) => Base::Rl(Decoding::Sample(k)),
                (_, Some(k), _) => Base::Rl(Decoding::MultiStart(k)),
                (_, _, Some(k)) if k <= VIEWS => Base::Rl(Decoding::Augment(k)),
                _ => return Err(unknown()),
            }
        };
        Ok(Method { base, polish })
    }

    /// The canonical name, as written in solution files, frames and tables.
    pub fn name(&self) -> String {
        let base = match self.base {
            Base::Classical(c) => c.name.to_string(),
            Base::Rl(Decoding::Greedy) => "rl-greedy".into(),
            Base::Rl(Decoding::Sample(k)) => format!("rl-sample-{k}"),
            Base::Rl(Decoding::MultiStart(k)) if k == DEFAULT_STARTS => "rl-multistart".into(),
            Base::Rl(Decoding::MultiStart(k)) => format!("rl-multistart-{k}"),
            Base::Rl(Decoding::Augment(k)) if k == VIEWS => "rl-augment".into(),
            Base::Rl(Decoding::Augment(k)) => format!("rl-augment-{k}"),
        };
        if self.polish {
            format!("{base}+polish")
        } else {
            base
        }
    }

    /// What the names look like, for error messages and `--help`.
    pub fn known() -> String {
        format!(
            "{}, rl-greedy, rl-sample-K, rl-multistart(-K), rl-augment(-K, K <= 8); each also as `name+polish`",
            classical_names().join(", ")
        )
    }

    /// Whether it decodes a trained policy.
    pub fn needs_policy(&self) -> bool {
        matches!(self.base, Base::Rl(_))
    }

    /// The grid parameters it reads: its base method's, and the search budget with
    /// `+polish`.
    pub fn reads(&self) -> Vec<Param> {
        let mut reads = match self.base {
            Base::Classical(c) => c.reads.to_vec(),
            Base::Rl(_) => vec![Param::Policy],
        };
        if self.polish && !reads.contains(&Param::SearchSeconds) {
            reads.push(Param::SearchSeconds);
        }
        reads
    }

    /// Whether its E is the proven optimum (or its bound) the others are measured against.
    pub fn proves_optimum(&self) -> bool {
        matches!(self.base, Base::Classical(c) if c.proves_optimum) && !self.polish
    }

    /// The same method followed by the local search; a method that proves the optimum is
    /// left as it is (there is nothing to improve).
    pub fn polished(self) -> Method {
        Method {
            polish: self.polish || !self.proves_optimum(),
            ..self
        }
    }

    /// Its solver: classical ones from the registry, RL decoders from `rl`, and the local
    /// search around either.
    pub fn build(
        &self,
        options: &SolverOptions,
        rl: &dyn BuildRl,
    ) -> Result<Box<dyn Solver>, BuildError> {
        let base = match self.base {
            Base::Classical(c) => (c.build)(options),
            Base::Rl(decoding) => rl.build_rl(decoding)?,
        };
        Ok(if self.polish {
            Box::new(Polished {
                inner: base,
                budget: options.polish_budget,
            })
        } else {
            base
        })
    }
}

impl fmt::Display for Method {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.name())
    }
}

impl FromStr for Method {
    type Err = UnknownMethod;
    /// A bare `rl-sample` is `rl-sample-10` ([`DEFAULT_SAMPLES`]).
    fn from_str(name: &str) -> Result<Method, UnknownMethod> {
        Method::parse_with(name, DEFAULT_SAMPLES)
    }
}

impl serde::Serialize for Method {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        s.serialize_str(&self.name())
    }
}

impl<'de> serde::Deserialize<'de> for Method {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Method, D::Error> {
        let name = String::deserialize(d)?;
        name.parse().map_err(serde::de::Error::custom)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_parse_once_and_print_back() {
        for name in [
            "rsa",
            "greedy",
            "ga",
            "exact",
            "rl-greedy",
            "rl-sample-5",
            "greedy+polish",
            "rl-sample-3+polish",
            "rl-sample-128",
            "rl-multistart",
            "rl-multistart-64+polish",
            "rl-augment",
            "rl-augment-2+polish",
        ] {
            let m: Method = name.parse().unwrap();
            assert_eq!(m.name(), name);
        }
        assert_eq!(
            Method::parse_with("rl-sample", 4).unwrap().name(),
            "rl-sample-4"
        );
        assert_eq!(
            "rl-sample".parse::<Method>().unwrap().name(),
            "rl-sample-10"
        );
        let m = "rl-multistart-16".parse::<Method>().unwrap();
        assert_eq!(m.base, Base::Rl(Decoding::MultiStart(16)));
        assert_eq!(m.name(), "rl-multistart");
        let m = "rl-augment-8".parse::<Method>().unwrap();
        assert_eq!(m.base, Base::Rl(Decoding::Augment(8)));
        assert_eq!(m.name(), "rl-augment");
        for bad in [
            "magic",
            "rl-sample-0",
            "rl-sample-x",
            "rl-multistart-0",
            "rl-augment-0",
            "rl-augment-9",
            "greedy+polish+polish",
            "",
        ] {
            let e = bad.parse::<Method>().unwrap_err().to_string();
            assert!(
                e.contains("unknown method") && e.contains("rl-sample-K"),
                "{e}"
            );
        }
    }

    #[test]
    fn a_method_knows_what_it_reads() {
        let m = |s: &str| s.parse::<Method>().unwrap();
        assert_eq!(
            m("ga+polish").reads(),
            [Param::Generations, Param::Population, Param::SearchSeconds]
        );
        assert!(m("greedy").reads().is_empty());
        assert_eq!(m("rl-greedy").reads(), [Param::Policy]);
        assert_eq!(
            m("exact").reads(),
            [
                Param::ExactSeconds,
                Param::ExactSurvivingGap,
                Param::ExactTangentError
            ]
        );
        assert_eq!(m("vlsn+polish").reads(), [Param::SearchSeconds]);
        assert!(m("rl-sample-3+polish").needs_policy() && !m("ga").needs_policy());
        assert!(m("exact").proves_optimum() && !m("exact+polish").proves_optimum());
        assert_eq!(m("exact").polished(), m("exact"));
        assert_eq!(m("greedy").polished(), m("greedy+polish"));
        assert_eq!(m("greedy+polish").polished(), m("greedy+polish"));
    }

    #[test]
    fn builds_classical_methods_and_refuses_rl_without_a_policy() {
        let options = SolverOptions::default();
        for name in classical_names() {
            let m: Method = format!("{name}+polish").parse().unwrap();
            assert_eq!(m.build(&options, &NoPolicy).unwrap().name(), m.name());
        }
        let e = "rl-greedy"
            .parse::<Method>()
            .unwrap()
            .build(&options, &NoPolicy);
        assert!(e.is_err_and(|e| e.to_string().contains("policy")));
    }
}
