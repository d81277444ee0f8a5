//! The parsers that read outside data, each with valid seeds made by the
//! real encoders and a round-trip check: whatever loads must save, and the
//! saved bytes must load again and save to the same bytes.
use tawdi::dataset::{Dataset, EpisodeHeader, Rollout, Trajectory};
use tawdi::policy::{Policy, PolicyConfig};
use tawdi_bridge::config::BridgeConfig;
use tawdi_bridge::natnet::{self, Frame, RigidBody, Version};
use tawdi_bridge::protocol::{self, Command, Mass, Message, Reset, ResetAck, State};
use tawdi_bridge::train::SigmaFile;
use tawdi_research::shard::{AnyShardFile, Merged, Shard, ShardFile};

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
        Target { name: "shard", seeds: shard_seeds(), check: shard },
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
    // The observation rule (docs/protocol.md, "Observations"): an entry beyond
    // f32's range or null decodes as non-finite — the bridge aborts the
    // episode on it — and such a message cannot be sent again.
    let obs = match &message {
        Message::State(s) => Some(&s.obs),
        Message::ResetAck(a) => Some(&a.obs),
        _ => None,
    };
    if obs.is_some_and(|o| o.iter().any(|x| !x.is_finite())) {
        return match protocol::encode(header.seq, header.stamp_us, &message) {
            Err(protocol::EncodeError::NonFinite) => Verdict::Accepted,
            other => Verdict::Broken(format!("a non-finite observation was encoded: {other:?}")),
        };
    }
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
        // At the machine's limits (issue 34): a mutation away is beyond them.
        b"[safety]\nmax_sigma_trace = 2.065\nmax_stale_ticks = 100\nmax_sequence_gap = 100\nlink_loss_ticks = 100\n\
          dt = 0.1\n[[safety.joints]]\nmax_velocity = 0.45\nmax_acceleration = 4.0\n\
          [[safety.joints]]\nmax_velocity = 0.65\nhas_deceleration_limits = true\nmax_deceleration = 4.0\n\
          [[safety.joints]]\nmax_velocity = 1.2\n[training]\niterations = 1000\n[training.policy]\nepochs = 100000\n"
            .to_vec(),
        b"task = \"reaching\"\n[safety]\nmax_sigma_trace = 2.0\n[[safety.joints]]\nmax_velocity = 1.0\nmin_position = -4.5\n\
          max_position = 4.5\nmax_acceleration = 40.0\n[emulator]\ncommand_timeout_ms = 60000\nsession_timeout_ms = 60000\n"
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
    // Limits it accepts are within the machine they describe (issue 34):
    // checked here from the task's actuators, independently of the checker.
    if let Ok(safety) = c.safety()
        && let Some(why) = beyond_the_machine(c.task, &safety)
    {
        return Verdict::Broken(format!("accepted safety limits beyond the machine: {why}"));
    }
    if let Ok(t) = c.training()
        && let Err(e) = tawdi_bridge::args::check_training(&t)
    {
        return Verdict::Broken(format!("accepted training values the flags refuse: {e}"));
    }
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

/// What in `s` is beyond the task's actuators, if anything.
fn beyond_the_machine(task: tawdi::TaskKind, s: &tawdi_bridge::safety::SafetyConfig) -> Option<String> {
    let info = task.info();
    if s.joints.len() != info.actuators.len() {
        return Some(format!("{} joints for {}", s.joints.len(), info.actuators.len()));
    }
    for (i, (j, a)) in s.joints.iter().zip(&info.actuators).enumerate() {
        let speed = a.max_speed.max(a.max_speed as f32 as f64);
        let ok = j.has_velocity_limits
            && j.has_position_limits
            && j.has_acceleration_limits
            && j.max_velocity.is_finite()
            && (0.0..=speed).contains(&j.max_velocity)
            && j.min_position >= a.position[0]
            && j.max_position <= a.position[1]
            && j.min_position <= j.max_position
            && (0.0..=a.max_acceleration).contains(&j.max_acceleration)
            && (!j.has_deceleration_limits || (0.0..=a.max_acceleration).contains(&j.max_deceleration));
        if !ok {
            return Some(format!("joint {i}: {j:?}"));
        }
    }
    let ticks = (tawdi_bridge::safety::MAX_TICKS_S / info.dt).ceil() as u32;
    let variance: f64 = info.actuators.iter().map(|a| a.max_speed * a.max_speed).sum();
    if s.max_stale_ticks > ticks || s.max_sequence_gap > ticks || s.link_loss_ticks > ticks {
        return Some(format!("tick counts {} {} {}", s.max_stale_ticks, s.max_sequence_gap, s.link_loss_ticks));
    }
    if s.max_sigma_trace.is_some_and(|t| !(0.0..=variance).contains(&t)) || !(s.dt > 0.0 && s.dt <= info.dt) {
        return Some(format!("max_sigma_trace {:?}, dt {}", s.max_sigma_trace, s.dt));
    }
    None
}

// --- shard.json of `tawdi merge` (tawdi_research::shard) ---

/// Small real shards (each the whole split, so that it merges alone): the
/// reaching task, one epoch, one test, run by the protocol itself (a few
/// milliseconds).
fn shard_seeds() -> Vec<Vec<u8>> {
    use tawdi::alg1::Method;
    use tawdi::parameter::{EPISODES, EPOCHS, ITERATIONS, TESTS};
    use tawdi_research::protocol::{Overrides, Protocol};
    let overrides =
        |k: usize, e: usize| Overrides::new().with(&ITERATIONS, k).with(&EPOCHS, 1).with(&TESTS, 1).with(&EPISODES, e);
    let protocols = [
        Protocol::new(tawdi::TaskKind::Reaching, &overrides(1, 2), vec![Method::TawDi, Method::BcAll], vec![0, 1]),
        Protocol::new(tawdi::TaskKind::Reaching, &overrides(2, 1), vec![Method::DartAll], vec![5]),
    ];
    let mut seeds = Vec::new();
    for p in protocols.into_iter().flatten() {
        let outputs = Shard::WHOLE.jobs(&p).into_iter().map(|j| p.run_output(j)).collect();
        if let Ok(text) = ShardFile::new(p, Shard::WHOLE, outputs).to_json() {
            seeds.push(text.into_bytes());
        }
    }
    seeds
}

fn shard(bytes: &[u8]) -> Verdict {
    let Ok(text) = std::str::from_utf8(bytes) else { return Verdict::Refused };
    let Ok(file) = AnyShardFile::from_json(text) else { return Verdict::Refused };
    // Saved and read again, it saves to the same bytes.
    let saved = match &file {
        AnyShardFile::Protocol(f) => f.to_json(),
        AnyShardFile::Sweep(f) => f.to_json(),
    };
    let Ok(saved) = saved else { return Verdict::Broken("a parsed shard does not save".into()) };
    // Compared as saved bytes: a record may hold NaN (an iteration without
    // weight), which no `==` finds equal to itself.
    let resaved = |f: &AnyShardFile| match f {
        AnyShardFile::Protocol(f) => f.to_json().ok(),
        AnyShardFile::Sweep(f) => f.to_json().ok(),
    };
    match AnyShardFile::from_json(&saved) {
        Ok(again) if resaved(&again).as_deref() == Some(saved.as_str()) => {}
        Ok(_) => return Verdict::Broken("a saved shard reads back as another".into()),
        Err(e) => return Verdict::Broken(format!("a saved shard does not read: {e}")),
    }
    // A merge of it alone is an answer or an error; what it accepts holds
    // exactly its protocol's jobs, each of its protocol's shape.
    let merged = tawdi_research::shard::merge_any(vec![("fuzz".into(), file)]);
    match merged {
        Ok(Merged::Protocol(p, outputs)) => {
            if outputs.len() != p.jobs().len() {
                return Verdict::Broken(format!("merged {} outputs for {} jobs", outputs.len(), p.jobs().len()));
            }
            if let Some(why) = outputs.iter().find_map(|o| tawdi_research::shard::output_problem(&p, o)) {
                return Verdict::Broken(format!("merged an output its protocol cannot produce: {why}"));
            }
            if let Some(why) = tawdi_research::shard::protocol_problem(&p) {
                return Verdict::Broken(format!("merged a protocol no run has: {why}"));
            }
            Verdict::Accepted
        }
        Ok(Merged::Sweep(..)) => Verdict::Accepted,
        Err(_) => Verdict::Refused,
    }
}
