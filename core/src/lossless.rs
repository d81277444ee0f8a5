//! Numbers that survive a JSON round trip exactly, NaN and infinities
//! included.
//!
//! JSON has no NaN or infinity: `serde_json` writes them as `null` and cannot
//! read `null` back into an `f64`. Fields marked
//! `#[serde(with = "crate::lossless")]` write a finite number as a JSON
//! number (shortest representation; with `float_roundtrip` it reads back to
//! the same bits) and a non-finite one as the string `"NaN"`, `"inf"` or
//! `"-inf"`; they read numbers, those strings, and `null` (as NaN, the way
//! older files wrote NaN). Works for `f64`, `Vec<_>` and `BTreeMap<String, _>`
//! of those, nested.

use std::collections::BTreeMap;

use serde::de::DeserializeOwned;
use serde::{Deserialize, Deserializer, Serialize, Serializer};

/// An `f64` in its lossless JSON form.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Num(pub f64);

impl Serialize for Num {
    fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        let x = self.0;
        if x.is_finite() {
            s.serialize_f64(x)
        } else if x.is_nan() {
            s.serialize_str("NaN")
        } else if x > 0.0 {
            s.serialize_str("inf")
        } else {
            s.serialize_str("-inf")
        }
    }
}

impl<'de> Deserialize<'de> for Num {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        #[derive(Deserialize)]
        #[serde(untagged)]
        enum Repr {
            Number(f64),
            Name(String),
            Null(()),
        }
        match Repr::deserialize(d)? {
            Repr::Number(x) => Ok(Num(x)),
            Repr::Null(()) => Ok(Num(f64::NAN)),
            Repr::Name(n) => match n.as_str() {
                "NaN" => Ok(Num(f64::NAN)),
                "inf" => Ok(Num(f64::INFINITY)),
                "-inf" => Ok(Num(f64::NEG_INFINITY)),
                _ => {
                    Err(serde::de::Error::custom(format!("expected a number, \"NaN\", \"inf\" or \"-inf\", not {n:?}")))
                }
            },
        }
    }
}

/// A value whose floats have a lossless JSON form.
pub trait Lossless: Sized {
    /// The same value with every `f64` as a [`Num`].
    type Repr: Serialize + DeserializeOwned;
    fn to_repr(&self) -> Self::Repr;
    fn from_repr(repr: Self::Repr) -> Self;
}

impl Lossless for f64 {
    type Repr = Num;
    fn to_repr(&self) -> Num {
        Num(*self)
    }
    fn from_repr(repr: Num) -> Self {
        repr.0
    }
}

impl<T: Lossless> Lossless for Vec<T> {
    type Repr = Vec<T::Repr>;
    fn to_repr(&self) -> Self::Repr {
        self.iter().map(Lossless::to_repr).collect()
    }
    fn from_repr(repr: Self::Repr) -> Self {
        repr.into_iter().map(T::from_repr).collect()
    }
}

impl<T: Lossless> Lossless for BTreeMap<String, T> {
    type Repr = BTreeMap<String, T::Repr>;
    fn to_repr(&self) -> Self::Repr {
        self.iter().map(|(k, v)| (k.clone(), v.to_repr())).collect()
    }
    fn from_repr(repr: Self::Repr) -> Self {
        repr.into_iter().map(|(k, v)| (k, T::from_repr(v))).collect()
    }
}

impl<T: Lossless> Lossless for Option<T> {
    type Repr = Option<T::Repr>;
    fn to_repr(&self) -> Self::Repr {
        self.as_ref().map(Lossless::to_repr)
    }
    fn from_repr(repr: Self::Repr) -> Self {
        repr.map(T::from_repr)
    }
}

impl<T: Lossless> Lossless for [T; 2]
where
    [T::Repr; 2]: Serialize + DeserializeOwned,
{
    type Repr = [T::Repr; 2];
    fn to_repr(&self) -> Self::Repr {
        [self[0].to_repr(), self[1].to_repr()]
    }
    fn from_repr(repr: Self::Repr) -> Self {
        let [a, b] = repr;
        [T::from_repr(a), T::from_repr(b)]
    }
}

/// `serialize_with` for `#[serde(with = "crate::lossless")]`.
pub fn serialize<T: Lossless, S: Serializer>(value: &T, s: S) -> Result<S::Ok, S::Error> {
    value.to_repr().serialize(s)
}

/// `deserialize_with` for `#[serde(with = "crate::lossless")]`.
pub fn deserialize<'de, T: Lossless, D: Deserializer<'de>>(d: D) -> Result<T, D::Error> {
    T::Repr::deserialize(d).map(T::from_repr)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[derive(Debug, Serialize, Deserialize)]
    struct Record {
        #[serde(with = "crate::lossless")]
        x: f64,
        #[serde(with = "crate::lossless")]
        xs: Vec<Vec<f64>>,
        #[serde(with = "crate::lossless")]
        by_name: BTreeMap<String, Vec<f64>>,
    }

    fn same_bits(a: f64, b: f64) -> bool {
        a.to_bits() == b.to_bits() || (a.is_nan() && b.is_nan())
    }

    #[test]
    fn every_float_reads_back_to_the_same_bits_nan_and_infinities_included() {
        let specials = [0.0, -0.0, 1.0 / 3.0, 5.000000000000001e-46, f64::MIN_POSITIVE, f64::MAX, f64::NAN];
        let r = Record {
            x: f64::NAN,
            xs: vec![specials.to_vec(), vec![f64::INFINITY, f64::NEG_INFINITY]],
            by_name: BTreeMap::from([("loss".to_string(), vec![f64::NAN, 2.5])]),
        };
        let text = serde_json::to_string(&r).unwrap();
        assert!(text.contains("\"NaN\"") && text.contains("\"inf\"") && text.contains("\"-inf\""), "{text}");
        let back: Record = serde_json::from_str(&text).unwrap();
        assert!(back.x.is_nan());
        for (a, b) in r.xs.iter().flatten().zip(back.xs.iter().flatten()) {
            assert!(same_bits(*a, *b), "{a} vs {b}");
        }
        assert!(back.by_name["loss"][0].is_nan() && back.by_name["loss"][1] == 2.5);
        assert_eq!(serde_json::to_string(&back).unwrap(), text, "the text is stable");
    }

    #[test]
    fn null_reads_as_nan_and_other_strings_are_refused() {
        let r: Record = serde_json::from_str(r#"{"x": null, "xs": [[null, 1]], "by_name": {}}"#).unwrap();
        assert!(r.x.is_nan() && r.xs[0][0].is_nan() && r.xs[0][1] == 1.0);
        let err = serde_json::from_str::<Record>(r#"{"x": "nan", "xs": [], "by_name": {}}"#).unwrap_err();
        assert!(err.to_string().contains("expected a number"), "{err}");
    }
}
