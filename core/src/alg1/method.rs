//! The methods compared in the paper: which trajectories count and with what
//! weight ([`Method::selection`]), and whether the demonstrator's actions are
//! disturbed ([`Method::injects_disturbance`]).

use serde::{Deserialize, Serialize};

/// The methods of the paper's evaluation, plus DAgger.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub enum Method {
    /// Behaviour cloning on the demonstrations above the optimality threshold.
    #[serde(rename = "BC*")]
    BcStar,
    /// Behaviour cloning on all demonstrations, uniformly.
    #[serde(rename = "BC°")]
    BcAll,
    /// DART on the demonstrations above the threshold.
    #[serde(rename = "DART*")]
    DartStar,
    /// DART on all demonstrations, uniformly.
    #[serde(rename = "DART°")]
    DartAll,
    /// Task-achievement weighting without disturbance injection (ablation).
    #[serde(rename = "TAW-BC")]
    TawBc,
    /// Task-achievement-weighted disturbance injection (the paper's method).
    #[serde(rename = "TAW-DI")]
    TawDi,
    /// DAgger: the learner acts, the demonstrators label (extra baseline).
    #[serde(rename = "DAgger")]
    Dagger,
}

/// How trajectories enter the policy and disturbance updates.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Selection {
    /// Every trajectory with weight 1 (plain BC / DART).
    Uniform,
    /// Weight 1 at or above the optimality threshold, else 0.
    Threshold,
    /// `w ∝ exp(R/β)`, Eq. (distribution_optimality_variable).
    AchievementWeighted,
}

impl Method {
    pub const ALL: [Method; 7] = [
        Method::TawDi,
        Method::TawBc,
        Method::DartAll,
        Method::DartStar,
        Method::BcAll,
        Method::BcStar,
        Method::Dagger,
    ];

    /// The paper's name: "TAW-DI", "DART°", "BC*", …
    pub fn name(self) -> &'static str {
        match self {
            Method::BcStar => "BC*",
            Method::BcAll => "BC°",
            Method::DartStar => "DART*",
            Method::DartAll => "DART°",
            Method::TawBc => "TAW-BC",
            Method::TawDi => "TAW-DI",
            Method::Dagger => "DAgger",
        }
    }

    /// Parse a paper name; ASCII spellings `BCo`, `DARTo`, `BC-all`,
    /// `DART-all`, `BC-star`, `DART-star` and lower case are accepted too
    /// (the same as `name.parse::<Method>()`).
    pub fn from_name(name: &str) -> Option<Method> {
        let n = name.to_ascii_lowercase().replace('°', "o");
        Some(match n.as_str() {
            "bc*" | "bc-star" | "bcstar" => Method::BcStar,
            "bco" | "bc-all" | "bcall" => Method::BcAll,
            "dart*" | "dart-star" | "dartstar" => Method::DartStar,
            "darto" | "dart-all" | "dartall" => Method::DartAll,
            "taw-bc" | "tawbc" => Method::TawBc,
            "taw-di" | "tawdi" => Method::TawDi,
            "dagger" => Method::Dagger,
            _ => return None,
        })
    }

    pub fn selection(self) -> Selection {
        match self {
            Method::BcStar | Method::DartStar => Selection::Threshold,
            Method::BcAll | Method::DartAll | Method::Dagger => Selection::Uniform,
            Method::TawBc | Method::TawDi => Selection::AchievementWeighted,
        }
    }

    pub fn injects_disturbance(self) -> bool {
        matches!(self, Method::DartStar | Method::DartAll | Method::TawDi)
    }

    /// One sentence for a student.
    pub fn summary(self) -> &'static str {
        match self {
            Method::BcStar => "Copy only the demonstrations judged optimal by a threshold; no disturbances.",
            Method::BcAll => "Copy every demonstration equally; no disturbances.",
            Method::DartStar => {
                "Copy only the optimal demonstrations, collected while noise pushes the demonstrator off course so that it shows how to recover."
            }
            Method::DartAll => "Copy every demonstration equally, collected under noise that teaches recovery.",
            Method::TawBc => "Copy every demonstration, weighted by how well it achieved the task; no disturbances.",
            Method::TawDi => {
                "Weight every demonstration by its task achievement, and inject noise whose size is estimated from the well-weighted demonstrations."
            }
            Method::Dagger => "Let the learner drive and have the demonstrators label the states it visits.",
        }
    }
}

/// A name that is none of the methods' spellings ([`Method::from_name`]).
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
#[error("unknown method {0:?} (known: TAW-DI, TAW-BC, DART°/DARTo, DART*, BC°/BCo, BC*, DAgger)")]
pub struct UnknownMethod(pub String);

impl std::str::FromStr for Method {
    type Err = UnknownMethod;

    fn from_str(name: &str) -> Result<Self, UnknownMethod> {
        Method::from_name(name).ok_or_else(|| UnknownMethod(name.to_owned()))
    }
}

impl std::fmt::Display for Method {
    /// The paper's name ([`Method::name`]).
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn method_names_round_trip() {
        for m in Method::ALL {
            assert_eq!(Method::from_name(m.name()), Some(m));
            let json = serde_json::to_string(&m).unwrap();
            assert_eq!(json, format!("\"{}\"", m.name()));
        }
        assert_eq!(Method::from_name("DARTo"), Some(Method::DartAll));
    }
}
