//! The parsers that read outside data, each with valid seeds made by the
//! real encoders and a round-trip check: whatever loads must save, and the
//! saved bytes must load again and save to the same bytes.
use tawdi::dataset::{Dataset, EpisodeHeader, Rollout, Trajectory};
use tawdi::policy::{Policy, PolicyConfig};
use tawdi_bridge::config::BridgeConfig;
use tawdi_bridge::natnet::{self, Frame, RigidBody, Version};
use tawdi_bridge::protocol::{self, Command, Mass, Message, Reset, ResetAck, State};
use tawdi_bridge::train::SigmaFile;

use crate::{Target, Verdict};

/// Every target.
pub fn all() -> Vec<Target> {
    vec![
        Target { name: "dataset", seeds: dataset_seeds(), check: dataset },
        Target { name: "policy", seeds: policy_seeds(), check: policy },
        Target { name: "datagram", seeds: datagram_seeds(), check: datagram },
        Target { name: "natnet", seeds: natnet_seeds(), check: natnet },
        Target { name: "sigma", seeds: sigma_seeds(), check: sigma },
        Target { name: "config", seeds: config_seeds(), check: config },
    ]
}

/// `Broken` unless `a == b`.
fn same(what: &str, a: &[u8], b: &[u8]) -> Verdict {
    if a == b {
        Verdict::Accepted
    } else {
        Verdict::Broken(format!("{what}: saving what was loaded is not stable ({} vs {} bytes)", a.len(), b.len()))
    }
}

// --- JSON Lines trajectories (tawdi::dataset) ---

fn trajectory(task: &str, obs_dim: usize, steps: usize, seed: u64) -> Trajectory {
    let mut h = EpisodeHeader::new(task, "optimal", Rollout::Demonstrator, obs_dim, 2);
    h.seed = seed;
    h.sigma = vec![vec![0.01, 0.0], vec![0.0, 0.02]];
    let mut tau = Trajectory::new(h);
    for t in 0..steps {
        let obs: Vec<f32> = (0..obs_dim).map(|i| (t * obs_dim + i) as f32 * 0.125 - 1.0).collect();
        tau.push(&obs, &[0.5, -0.25], &[0.55, -0.2], (t % 3) as u32);
    }
    tau.footer.steps = steps;
    tau.footer.achievement = -0.75;
    tau
}

fn dataset_seeds() -> Vec<Vec<u8>> {
    let one = Dataset { trajectories: vec![trajectory("reaching", 4, 3, 1)] };
    let two = Dataset { trajectories: vec![trajectory("reaching", 4, 2, 2), trajectory("excavation", 6, 4, 3)] };
    [one, two].iter().filter_map(|d| d.to_jsonl().ok()).map(String::into_bytes).collect()
}

fn dataset(bytes: &[u8]) -> Verdict {
    // The recovering reader must never panic, whatever the input.
    let _ = Dataset::recover_jsonl(bytes);
    let Ok(d) = Dataset::from_jsonl(bytes) else { return Verdict::Refused };
    for tau in &d.trajectories {
        let finite = tau.obs.iter().chain(&tau.labels).chain(&tau.executed).all(|v| v.is_finite());
        if !finite {
            return Verdict::Broken("the strict reader accepted a non-finite value".into());
        }
    }
    let Ok(saved) = d.to_jsonl() else { return Verdict::Broken("a loaded dataset does not save".into()) };
    match Dataset::from_jsonl(saved.as_bytes()) {
        Ok(again) => match again.to_jsonl() {
            Ok(resaved) => same("dataset", saved.as_bytes(), resaved.as_bytes()),
            Err(e) => Verdict::Broken(format!("reloaded dataset does not save: {e}")),
        },
        Err(e) => Verdict::Broken(format!("a saved dataset does not load: {e}")),
    }
}

// --- safetensors policies (tawdi::policy) ---

fn policy_seeds() -> Vec<Vec<u8>> {
    let small = PolicyConfig { hidden: vec![3], ..Default::default() };
    vec![Policy::new(4, 2, &small, 1).to_safetensors(), Policy::new(2, 1, &PolicyConfig::default(), 2).to_safetensors()]
}

fn policy(bytes: &[u8]) -> Verdict {
    let Ok(p) = Policy::from_safetensors(bytes) else { return Verdict::Refused };
    // A loaded policy must act without panicking and say what it computes.
    let obs = vec![0.5f32; p.obs_dim()];
    let mut action = vec![0.0f32; p.action_dim()];
    p.act(&obs, &mut action);
    let saved = p.to_safetensors();
    match Policy::from_safetensors(&saved) {
        Ok(again) => same("policy", &saved, &again.to_safetensors()),
        Err(e) => Verdict::Broken(format!("a saved policy does not load: {e}")),
    }
}

// --- wire datagrams (tawdi_bridge::protocol) ---

fn datagram_seeds() -> Vec<Vec<u8>> {
    let messages = [
        Message::Command(Command { velocity: vec![0.1, -0.2, 0.3], stop: false }),
        Message::State(State {
            step: 3,
            frame: 17,
            obs: vec![0.5; 31],
            applied: vec![0.1, 0.0, -0.1],
            command_seq: 2,
            done: false,
            achievement: Some(12.5),
            timed_out: false,
        }),
        Message::Reset(Reset { seed: 42 }),
        Message::ResetAck(ResetAck {
            seed: 42,
            task: "excavation".into(),
            obs_dim: 31,
            action_dim: 3,
            horizon: 600,
            dt: 0.1,
            obs: vec![0.25; 31],
            frame: 0,
            next_state_seq: 1,
        }),
        Message::Mass(Mass { kg: 60.8, step: 5 }),
    ];
    messages.iter().enumerate().filter_map(|(i, m)| protocol::encode(i as u32, 1000 + i as u64, m).ok()).collect()
}

fn datagram(bytes: &[u8]) -> Verdict {
    let Ok((header, message)) = protocol::decode(bytes) else { return Verdict::Refused };
    let Ok(saved) = protocol::encode(header.seq, header.stamp_us, &message) else {
        return Verdict::Broken("a decoded datagram does not encode".into());
    };
    match protocol::decode(&saved) {
        Ok((h, m)) => match protocol::encode(h.seq, h.stamp_us, &m) {
            Ok(again) => same("datagram", &saved, &again),
            Err(e) => Verdict::Broken(format!("re-decoded datagram does not encode: {e}")),
        },
        Err(e) => Verdict::Broken(format!("an encoded datagram does not decode: {e}")),
    }
}

// --- NatNet frames (tawdi_bridge::natnet) ---

const VERSIONS: [Version; 3] = [Version::V3_0, Version::V4_0, Version::V4_1];

fn natnet_seeds() -> Vec<Vec<u8>> {
    let body = |id: i32, x: f32| RigidBody {
        id,
        position: [x, 1.0, -2.0],
        orientation: [0.0, 0.0, 0.0, 1.0],
        mean_error: 0.001,
        tracking_valid: true,
    };
    let frame = Frame { frame_number: 9, rigid_bodies: vec![body(1, 0.5), body(2, -0.5), body(3, 1.5)] };
    // The first byte picks the stream version, the rest is the packet.
    VERSIONS
        .iter()
        .enumerate()
        .map(|(i, v)| {
            let mut input = vec![i as u8];
            input.extend(natnet::encode_frame(&frame, *v));
            input
        })
        .collect()
}

fn natnet(bytes: &[u8]) -> Verdict {
    let Some((&which, packet)) = bytes.split_first() else { return Verdict::Refused };
    let version = VERSIONS[which as usize % VERSIONS.len()];
    let Ok(frame) = natnet::decode_frame(packet, version) else { return Verdict::Refused };
    let saved = natnet::encode_frame(&frame, version);
    match natnet::decode_frame(&saved, version) {
        Ok(again) => same("natnet", &saved, &natnet::encode_frame(&again, version)),
        Err(e) => Verdict::Broken(format!("an encoded frame does not decode: {e}")),
    }
}

// --- sigma.json (tawdi_bridge::train::SigmaFile) ---

fn sigma_seeds() -> Vec<Vec<u8>> {
    let d = |rows: Vec<Vec<f64>>| tawdi::Disturbance::new(tawdi::linalg::Matrix::from_rows(&rows));
    [
        SigmaFile::new(1, &d(vec![vec![0.01, 0.0, 0.0], vec![0.0, 0.02, 0.001], vec![0.0, 0.001, 0.03]])),
        SigmaFile::new(4, &d(vec![vec![0.05, 0.01], vec![0.01, 0.04]])),
    ]
    .iter()
    .filter_map(|f| serde_json::to_vec(f).ok())
    .collect()
}

fn sigma(bytes: &[u8]) -> Verdict {
    // The cap of the excavation task; any dimension.
    let Ok((file, d)) = SigmaFile::parse(bytes, None, Some(0.1)) else { return Verdict::Refused };
    let trace = d.trace();
    if !(trace.is_finite() && (0.0..=0.1 * (1.0 + 1e-9)).contains(&trace)) {
        return Verdict::Broken(format!("accepted a Σ with trace {trace}"));
    }
    let Ok(saved) = serde_json::to_vec(&SigmaFile::new(file.iteration, &d)) else {
        return Verdict::Broken("an accepted Σ does not save".into());
    };
    match SigmaFile::parse(&saved, None, Some(0.1)) {
        Ok((f2, d2)) => match serde_json::to_vec(&SigmaFile::new(f2.iteration, &d2)) {
            Ok(again) => same("sigma", &saved, &again),
            Err(e) => Verdict::Broken(format!("re-read Σ does not save: {e}")),
        },
        Err(e) => Verdict::Broken(format!("a saved Σ does not load: {e}")),
    }
}

// --- the bridge's TOML configuration (tawdi_bridge::config) ---

/// The example configuration of docs/bridge.md, as users copy it.
const BRIDGE_DOC: &str = include_str!("../../docs/bridge.md");

fn config_seeds() -> Vec<Vec<u8>> {
    let mut seeds = vec![
        b"task = \"reaching\"\nrate_hz = 20.0\n".to_vec(),
        b"[safety]\nmax_sigma_trace = 0.3\n[[safety.joints]]\nmax_velocity = 0.2\n[training]\ntemperature = 300.0\n"
            .to_vec(),
    ];
    if let Some(section) = BRIDGE_DOC.find("## Configuration").map(|i| &BRIDGE_DOC[i..])
        && let Some(start) = section.find("```toml\n").map(|i| i + "```toml\n".len())
        && let Some(len) = section[start..].find("```")
    {
        seeds.push(section.as_bytes()[start..start + len].to_vec());
    }
    seeds
}

fn config(bytes: &[u8]) -> Verdict {
    let Ok(text) = std::str::from_utf8(bytes) else { return Verdict::Refused };
    let Ok(c) = BridgeConfig::parse(text) else { return Verdict::Refused };
    // What the commands derive from it must be an answer or an error, never
    // a panic; a rate or limits it accepts must be usable numbers.
    if let Ok(rate) = c.rate_hz()
        && !(rate.is_finite() && rate > 0.0)
    {
        return Verdict::Broken(format!("accepted a control rate of {rate} Hz"));
    }
    let _ = c.safety();
    let _ = c.training();
    // The parsed value saves (as JSON: the toml crate is built parse-only)
    // and loads again to the same value.
    let Ok(saved) = serde_json::to_vec(&c) else { return Verdict::Broken("a parsed config does not save".into()) };
    match serde_json::from_slice::<BridgeConfig>(&saved) {
        Ok(again) => match serde_json::to_vec(&again) {
            Ok(resaved) => same("config", &saved, &resaved),
            Err(e) => Verdict::Broken(format!("re-read config does not save: {e}")),
        },
        Err(e) => Verdict::Broken(format!("a saved config does not load: {e}")),
    }
}
