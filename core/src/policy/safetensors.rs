//! Saving and loading: the safetensors format.
//!
//! A policy file is the network's tensors and its [`PolicyConfig`] in
//! safetensors (<https://huggingface.co/docs/safetensors>), readable from
//! Python. Reading one that is truncated, corrupt or foreign is a
//! [`PolicyFileError`], never a panic.

use serde::{Deserialize, Serialize};

use super::{Dense, Policy, PolicyConfig};

/// Errors of reading a policy file.
#[derive(Debug, thiserror::Error, PartialEq)]
pub enum PolicyFileError {
    /// The file's configuration is refused by [`PolicyConfig::validate`]
    /// (it would not save again as it was read).
    #[error("invalid configuration: {0}")]
    InvalidConfig(String),
    #[error("policy file is truncated ({0})")]
    Truncated(&'static str),
    #[error("policy file header is invalid: {0}")]
    InvalidHeader(String),
    #[error("policy file is not a tawdi policy: {0}")]
    NotAPolicy(String),
    #[error("tensor `{0}` is missing")]
    MissingTensor(String),
    #[error("tensor `{name}` has shape {got:?}, expected {expected:?}")]
    ShapeMismatch { name: String, expected: Vec<usize>, got: Vec<usize> },
    #[error("tensor `{0}` has an unsupported dtype (only F32 is read)")]
    UnsupportedDtype(String),
    #[error("tensor `{0}` holds non-finite values")]
    NonFiniteTensor(String),
}

/// The safetensors header of one tensor.
#[derive(Serialize, Deserialize)]
struct TensorInfo {
    dtype: String,
    shape: Vec<usize>,
    data_offsets: [usize; 2],
}

const FORMAT_NAME: &str = "tawdi-policy";
const FORMAT_VERSION: &str = "1";
/// Refuse headers larger than this (the safetensors reference does the same).
const MAX_HEADER: usize = 100 * 1024 * 1024;

/// Serde writes a policy as its safetensors bytes ([`Policy::to_safetensors`]:
/// every weight to the bit) and reads them with [`Policy::from_safetensors`]'s
/// checks: a policy inside a job or a learner sent to a Web Worker
/// (`app/src/workers.rs`).
impl Serialize for Policy {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        s.serialize_bytes(&self.to_safetensors())
    }
}

impl<'de> Deserialize<'de> for Policy {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        let bytes = Vec::<u8>::deserialize(d)?;
        Policy::from_safetensors(&bytes).map_err(serde::de::Error::custom)
    }
}

impl Policy {
    /// Serialise to the safetensors format: an 8-byte little-endian header
    /// length, a JSON header, and the raw little-endian F32 data. Tensors:
    /// `input_mean [obs]`, `input_std [obs]`, `layers.{l}.weight [out, in]`,
    /// `layers.{l}.bias [out]`; `__metadata__` holds the format name and the
    /// [`PolicyConfig`] as JSON. Python reads it with
    /// `safetensors.numpy.load_file` (or by hand with `struct` and `json`).
    pub fn to_safetensors(&self) -> Vec<u8> {
        let mut tensors: Vec<(String, Vec<usize>, Vec<f32>)> = vec![
            ("input_mean".into(), vec![self.obs_dim()], self.input_mean.clone()),
            ("input_std".into(), vec![self.obs_dim()], self.input_std.clone()),
        ];
        for (l, layer) in self.layers.iter().enumerate() {
            let mut w = vec![0.0f32; layer.w_t.len()];
            for i in 0..layer.in_dim {
                for o in 0..layer.out_dim {
                    w[o * layer.in_dim + i] = layer.w_t[i * layer.out_dim + o];
                }
            }
            tensors.push((format!("layers.{l}.weight"), vec![layer.out_dim, layer.in_dim], w));
            tensors.push((format!("layers.{l}.bias"), vec![layer.out_dim], layer.b.clone()));
        }
        let mut header = serde_json::Map::new();
        let mut meta = serde_json::Map::new();
        meta.insert("format".into(), FORMAT_NAME.into());
        meta.insert("version".into(), FORMAT_VERSION.into());
        meta.insert("num_layers".into(), self.layers.len().to_string().into());
        meta.insert("config".into(), serde_json::to_string(&self.config).expect("config serialises").into());
        header.insert("__metadata__".into(), meta.into());
        let mut offset = 0;
        for (name, shape, data) in &tensors {
            let len = data.len() * 4;
            let info = TensorInfo { dtype: "F32".into(), shape: shape.clone(), data_offsets: [offset, offset + len] };
            header.insert(name.clone(), serde_json::to_value(info).expect("tensor info serialises"));
            offset += len;
        }
        let mut header_bytes = serde_json::to_vec(&header).expect("header serialises");
        // Pad the header with spaces to an 8-byte boundary, as the reference does.
        while !header_bytes.len().is_multiple_of(8) {
            header_bytes.push(b' ');
        }
        let mut out = Vec::with_capacity(8 + header_bytes.len() + offset);
        out.extend_from_slice(&(header_bytes.len() as u64).to_le_bytes());
        out.extend_from_slice(&header_bytes);
        for (_, _, data) in &tensors {
            for v in data {
                out.extend_from_slice(&v.to_le_bytes());
            }
        }
        out
    }

    /// Parse a policy written by [`Policy::to_safetensors`]. Truncated,
    /// corrupt or foreign files give a [`PolicyFileError`], never a panic.
    pub fn from_safetensors(bytes: &[u8]) -> Result<Policy, PolicyFileError> {
        if bytes.len() < 8 {
            return Err(PolicyFileError::Truncated("no header length"));
        }
        let header_len = u64::from_le_bytes(bytes[..8].try_into().expect("8 bytes"));
        if header_len > MAX_HEADER as u64 {
            return Err(PolicyFileError::InvalidHeader(format!("header length {header_len} is implausible")));
        }
        let header_len = header_len as usize;
        let Some(header_bytes) = bytes.get(8..8 + header_len) else {
            return Err(PolicyFileError::Truncated("header"));
        };
        let header: serde_json::Map<String, serde_json::Value> =
            serde_json::from_slice(header_bytes).map_err(|e| PolicyFileError::InvalidHeader(e.to_string()))?;
        let data = &bytes[8 + header_len..];
        let meta = header
            .get("__metadata__")
            .and_then(|m| m.as_object())
            .ok_or_else(|| PolicyFileError::NotAPolicy("no __metadata__".into()))?;
        if meta.get("format").and_then(|f| f.as_str()) != Some(FORMAT_NAME) {
            return Err(PolicyFileError::NotAPolicy("metadata format is not tawdi-policy".into()));
        }
        let config: PolicyConfig = meta
            .get("config")
            .and_then(|c| c.as_str())
            .ok_or_else(|| PolicyFileError::NotAPolicy("no config".into()))
            .and_then(|c| serde_json::from_str(c).map_err(|e| PolicyFileError::InvalidHeader(e.to_string())))?;
        if let Some(why) = config.invalid_reason() {
            return Err(PolicyFileError::InvalidConfig(why.into()));
        }
        let num_layers: usize = meta
            .get("num_layers")
            .and_then(|c| c.as_str())
            .and_then(|s| s.parse().ok())
            .ok_or_else(|| PolicyFileError::NotAPolicy("no num_layers".into()))?;
        if num_layers == 0 || num_layers > 64 {
            return Err(PolicyFileError::NotAPolicy(format!("{num_layers} layers")));
        }
        let tensor = |name: &str| -> Result<(Vec<usize>, Vec<f32>), PolicyFileError> {
            let value = header.get(name).ok_or_else(|| PolicyFileError::MissingTensor(name.into()))?;
            let info: TensorInfo = serde_json::from_value(value.clone())
                .map_err(|e| PolicyFileError::InvalidHeader(format!("{name}: {e}")))?;
            if info.dtype != "F32" {
                return Err(PolicyFileError::UnsupportedDtype(name.into()));
            }
            let [start, end] = info.data_offsets;
            let count = info.shape.iter().try_fold(1usize, |acc, &s| acc.checked_mul(s));
            if start > end || count.and_then(|c| c.checked_mul(4)) != Some(end - start) {
                return Err(PolicyFileError::InvalidHeader(format!("{name}: offsets do not match shape")));
            }
            let raw = data.get(start..end).ok_or(PolicyFileError::Truncated("tensor data"))?;
            let values: Vec<f32> =
                raw.chunks_exact(4).map(|c| f32::from_le_bytes(c.try_into().expect("4 bytes"))).collect();
            if values.iter().any(|v| !v.is_finite()) {
                return Err(PolicyFileError::NonFiniteTensor(name.into()));
            }
            Ok((info.shape, values))
        };
        let expect_shape = |name: &str, got: &[usize], expected: &[usize]| -> Result<(), PolicyFileError> {
            if got != expected {
                return Err(PolicyFileError::ShapeMismatch {
                    name: name.into(),
                    expected: expected.to_vec(),
                    got: got.to_vec(),
                });
            }
            Ok(())
        };
        let (mean_shape, input_mean) = tensor("input_mean")?;
        if mean_shape.len() != 1 {
            return Err(PolicyFileError::ShapeMismatch {
                name: "input_mean".into(),
                expected: vec![0],
                got: mean_shape,
            });
        }
        let obs_dim = mean_shape[0];
        let (std_shape, input_std) = tensor("input_std")?;
        expect_shape("input_std", &std_shape, &[obs_dim])?;
        if input_std.iter().any(|s| *s <= 0.0) {
            return Err(PolicyFileError::InvalidHeader("input_std must be positive".into()));
        }
        let mut layers = Vec::with_capacity(num_layers);
        let mut in_dim = obs_dim;
        for l in 0..num_layers {
            let wname = format!("layers.{l}.weight");
            let (wshape, w) = tensor(&wname)?;
            if wshape.len() != 2 || wshape[1] != in_dim {
                return Err(PolicyFileError::ShapeMismatch { name: wname, expected: vec![0, in_dim], got: wshape });
            }
            let out_dim = wshape[0];
            if l + 1 < num_layers && config.hidden.get(l) != Some(&out_dim) {
                return Err(PolicyFileError::ShapeMismatch {
                    name: wname,
                    expected: config.hidden.clone(),
                    got: wshape,
                });
            }
            let bname = format!("layers.{l}.bias");
            let (bshape, b) = tensor(&bname)?;
            expect_shape(&bname, &bshape, &[out_dim])?;
            let mut w_t = vec![0.0f32; w.len()];
            for o in 0..out_dim {
                for i in 0..in_dim {
                    w_t[i * out_dim + o] = w[o * in_dim + i];
                }
            }
            layers.push(Dense { in_dim, out_dim, w_t, b });
            in_dim = out_dim;
        }
        if config.hidden.len() + 1 != num_layers {
            return Err(PolicyFileError::NotAPolicy("config.hidden does not match the layers".into()));
        }
        Ok(Policy { config, layers, input_mean, input_std })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::policy::tests::toy_data;
    use crate::policy::{TrainingError, train};
    use crate::rng::rng_from_seed;
    use rand::Rng;

    #[test]
    fn safetensors_round_trip() {
        let config = PolicyConfig { epochs: 2, hidden: vec![8, 6], ..Default::default() };
        let (policy, _) = train(&config, toy_data(50, true, 1), 7).unwrap();
        let bytes = policy.to_safetensors();
        let back = Policy::from_safetensors(&bytes).unwrap();
        assert_eq!(policy, back);
        let obs = [0.3f32, -0.2, 1.0];
        let (mut a, mut b) = ([0.0f32; 2], [0.0f32; 2]);
        policy.act(&obs, &mut a);
        back.act(&obs, &mut b);
        assert_eq!(a, b);
    }

    #[test]
    fn a_policy_file_whose_config_would_not_save_again_is_refused() {
        // Found by the fuzzer: 1e39 parses as an f32 step size of ∞, which
        // saves as `null` and then no longer loads.
        let (policy, _) = train(&PolicyConfig { epochs: 1, ..Default::default() }, toy_data(20, false, 1), 7).unwrap();
        let bytes = policy.to_safetensors();
        let header_len = u64::from_le_bytes(bytes[..8].try_into().unwrap()) as usize;
        let header = std::str::from_utf8(&bytes[8..8 + header_len]).unwrap();
        for (field, bad) in [("learning_rate", "1e39"), ("adam_beta2", "1.5"), ("adam_eps", "-1")] {
            let key = format!("\\\"{field}\\\":");
            let at = header.find(&key).unwrap_or_else(|| panic!("{field} in {header}")) + key.len();
            let end = at + header[at..].find([',', '}']).unwrap();
            let edited = format!("{}{bad}{}", &header[..at], &header[end..]);
            let mut b = (edited.len() as u64).to_le_bytes().to_vec();
            b.extend_from_slice(edited.as_bytes());
            b.extend_from_slice(&bytes[8 + header_len..]);
            // 1e39 is beyond f32: the exact float parser refuses it while
            // reading (InvalidHeader); the others parse and are refused by
            // the config's own check.
            let got = Policy::from_safetensors(&b);
            assert!(
                matches!(got, Err(PolicyFileError::InvalidConfig(_)) | Err(PolicyFileError::InvalidHeader(_))),
                "{field} = {bad}: {got:?}"
            );
            assert!(bad == "1e39" || matches!(got, Err(PolicyFileError::InvalidConfig(_))), "{field} = {bad}: {got:?}");
        }
    }

    #[test]
    fn corrupt_policy_files_are_typed_errors() {
        let (policy, _) = train(&PolicyConfig { epochs: 1, ..Default::default() }, toy_data(20, false, 1), 7).unwrap();
        let bytes = policy.to_safetensors();
        // Every truncation is an error, never a panic.
        for cut in [0, 4, 8, 20, bytes.len() / 2, bytes.len() - 1] {
            assert!(Policy::from_safetensors(&bytes[..cut]).is_err(), "cut at {cut}");
        }
        assert!(matches!(Policy::from_safetensors(&bytes[..bytes.len() - 1]), Err(PolicyFileError::Truncated(_))));
        // A huge header length.
        let mut b = bytes.clone();
        b[..8].copy_from_slice(&u64::MAX.to_le_bytes());
        assert!(matches!(Policy::from_safetensors(&b), Err(PolicyFileError::InvalidHeader(_))));
        // Garbage in the JSON header.
        let mut b = bytes.clone();
        b[9] = b'!';
        assert!(matches!(Policy::from_safetensors(&b), Err(PolicyFileError::InvalidHeader(_))));
        // A NaN weight.
        let mut b = bytes.clone();
        let n = b.len();
        b[n - 4..].copy_from_slice(&f32::NAN.to_le_bytes());
        assert!(matches!(Policy::from_safetensors(&b), Err(PolicyFileError::NonFiniteTensor(_))));
        // Random bytes.
        let mut rng = rng_from_seed(1);
        for _ in 0..200 {
            let len = rng.random_range(0..300);
            let junk: Vec<u8> = (0..len).map(|_| rng.random()).collect();
            assert!(Policy::from_safetensors(&junk).is_err());
        }
    }

    /// One check behind both errors: a configuration that training refuses
    /// is refused in a policy file too, with the same words.
    #[test]
    fn a_file_config_is_refused_as_training_refuses_it() {
        let (policy, _) = train(&PolicyConfig { epochs: 1, ..Default::default() }, toy_data(20, false, 1), 7).unwrap();
        let bad = [
            PolicyConfig { batch_size: 0, ..policy.config.clone() },
            PolicyConfig { adam_beta1: 1.0, ..policy.config.clone() },
            PolicyConfig { adam_eps: 0.0, ..policy.config.clone() },
            PolicyConfig { final_learning_rate: Some(-1.0), ..policy.config.clone() },
        ];
        for config in bad {
            let Err(TrainingError::InvalidConfig(why)) = config.validate() else { panic!("{config:?} is accepted") };
            let file = Policy { config: config.clone(), ..policy.clone() }.to_safetensors();
            let got = Policy::from_safetensors(&file);
            assert_eq!(got, Err(PolicyFileError::InvalidConfig(why.clone())), "{config:?}");
            assert_eq!(got.unwrap_err().to_string(), TrainingError::InvalidConfig(why).to_string());
        }
    }
}
