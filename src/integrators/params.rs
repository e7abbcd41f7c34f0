//! Parameters declared once: name, kind, range, default and a one-line meaning. The command
//! line validates `--param KEY=VALUE` against these, and the viewer builds its panels from them.

use std::collections::BTreeMap;
use std::fmt;

#[derive(Clone, Debug, PartialEq)]
pub enum ParamKind {
    Int {
        min: i64,
        max: i64,
    },
    Float {
        min: f64,
        max: f64,
    },
    Choice(&'static [&'static str]),
    /// A MIS heuristic: `balance`, `power`, or `fixed:W` with W in [0, 1].
    Heuristic,
}

#[derive(Clone, Debug)]
pub struct ParamSpec {
    pub name: &'static str,
    pub kind: ParamKind,
    pub default: &'static str,
    pub help: &'static str,
}

#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Heuristic {
    Balance,
    Power,
    /// The BSDF strategy's weight; the light strategy gets 1 − W.
    Fixed(f32),
}

impl Heuristic {
    pub fn parse(s: &str) -> Option<Self> {
        match s {
            "balance" => Some(Heuristic::Balance),
            "power" => Some(Heuristic::Power),
            _ => {
                let w: f32 = s.strip_prefix("fixed:")?.parse().ok()?;
                (0.0..=1.0).contains(&w).then_some(Heuristic::Fixed(w))
            }
        }
    }
}

impl fmt::Display for Heuristic {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Heuristic::Balance => write!(f, "balance"),
            Heuristic::Power => write!(f, "power"),
            Heuristic::Fixed(w) => write!(f, "fixed:{w}"),
        }
    }
}

impl ParamSpec {
    /// Checks a textual value against this parameter's kind and range.
    pub fn validate(&self, value: &str) -> Result<(), String> {
        let bad = |why: String| Err(format!("{}={value}: {why}", self.name));
        match &self.kind {
            ParamKind::Int { min, max } => match value.parse::<i64>() {
                Ok(v) if v >= *min && v <= *max => Ok(()),
                Ok(_) => bad(format!("out of range [{min}, {max}]")),
                Err(_) => bad(format!("not an integer in [{min}, {max}]")),
            },
            ParamKind::Float { min, max } => match value.parse::<f64>() {
                Ok(v) if v >= *min && v <= *max => Ok(()),
                Ok(_) => bad(format!("out of range [{min}, {max}]")),
                Err(_) => bad(format!("not a number in [{min}, {max}]")),
            },
            ParamKind::Choice(options) => {
                if options.contains(&value) {
                    Ok(())
                } else {
                    bad(format!("valid values: {}", options.join(", ")))
                }
            }
            ParamKind::Heuristic => match Heuristic::parse(value) {
                Some(_) => Ok(()),
                None => bad("valid values: balance, power, fixed:W with W in [0, 1]".into()),
            },
        }
    }

    pub fn describe_kind(&self) -> String {
        match &self.kind {
            ParamKind::Int { min, max } => format!("integer in [{min}, {max}]"),
            ParamKind::Float { min, max } => format!("number in [{min}, {max}]"),
            ParamKind::Choice(o) => o.join(" | "),
            ParamKind::Heuristic => "balance | power | fixed:W".into(),
        }
    }
}

/// Validated parameter values: every declared parameter has one (its default if not given).
#[derive(Clone, Debug, PartialEq)]
pub struct ParamValues {
    values: BTreeMap<&'static str, String>,
}

impl ParamValues {
    /// Applies `given` (key, value) pairs over the defaults of `specs`. An unknown key or a bad
    /// value is an error that lists what is valid.
    pub fn new(specs: &[ParamSpec], given: &[(String, String)]) -> Result<Self, String> {
        let mut values: BTreeMap<&'static str, String> = specs
            .iter()
            .map(|s| (s.name, s.default.to_string()))
            .collect();
        for (key, value) in given {
            let Some(spec) = specs.iter().find(|s| s.name == key) else {
                let names: Vec<&str> = specs.iter().map(|s| s.name).collect();
                return Err(format!(
                    "unknown parameter '{key}'; valid parameters: {}",
                    names.join(", ")
                ));
            };
            spec.validate(value)?;
            values.insert(spec.name, value.clone());
        }
        Ok(ParamValues { values })
    }

    pub fn get(&self, name: &str) -> &str {
        self.values.get(name).map(String::as_str).unwrap_or("")
    }

    pub fn int(&self, name: &str) -> i64 {
        self.get(name).parse().unwrap_or(0)
    }

    pub fn float(&self, name: &str) -> f64 {
        self.get(name).parse().unwrap_or(0.0)
    }

    pub fn heuristic(&self, name: &str) -> Heuristic {
        Heuristic::parse(self.get(name)).unwrap_or(Heuristic::Balance)
    }

    pub fn iter(&self) -> impl Iterator<Item = (&'static str, &str)> {
        self.values.iter().map(|(k, v)| (*k, v.as_str()))
    }

    /// The (key, value) pairs, for handing on to another constructor.
    pub fn pairs(&self) -> Vec<(String, String)> {
        self.iter()
            .map(|(k, v)| (k.to_string(), v.to_string()))
            .collect()
    }
}

/// Parameters every integrator shares.
pub fn common_params() -> Vec<ParamSpec> {
    vec![
        ParamSpec {
            name: "max_depth",
            kind: ParamKind::Int {
                min: 1,
                max: 100_000,
            },
            default: "64",
            help: "longest path, in segments from the camera (1 = lights seen directly)",
        },
        ParamSpec {
            name: "rr_depth",
            kind: ParamKind::Int {
                min: 1,
                max: 100_000,
            },
            default: "5",
            help: "path depth from which Russian roulette may end paths",
        },
        ParamSpec {
            name: "sampler",
            kind: ParamKind::Choice(&crate::sampler::SamplerKind::NAMES),
            default: "sobol",
            help: "sample stream: independent (PCG32) or Owen-scrambled Sobol",
        },
    ]
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn validation_names_what_is_valid() {
        let mut specs = common_params();
        specs.push(ParamSpec {
            name: "heuristic",
            kind: ParamKind::Heuristic,
            default: "balance",
            help: "",
        });
        let ok = ParamValues::new(&specs, &[("heuristic".into(), "fixed:0.25".into())]).unwrap();
        assert_eq!(ok.heuristic("heuristic"), Heuristic::Fixed(0.25));
        assert_eq!(ok.int("max_depth"), 64);
        let e = ParamValues::new(&specs, &[("radius".into(), "1".into())]).unwrap_err();
        assert!(e.contains("max_depth") && e.contains("heuristic"), "{e}");
        let e = ParamValues::new(&specs, &[("sampler".into(), "halton".into())]).unwrap_err();
        assert!(e.contains("independent, sobol"), "{e}");
        let e = ParamValues::new(&specs, &[("max_depth".into(), "0".into())]).unwrap_err();
        assert!(e.contains("[1, 100000]"), "{e}");
        assert!(ParamValues::new(&specs, &[("heuristic".into(), "fixed:1.5".into())]).is_err());
    }
}
