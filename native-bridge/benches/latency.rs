//! Command → state latency over UDP on 127.0.0.1 against the emulator, and
//! the cost of the pieces of a control tick. Prints medians and p99; asserts
//! nothing. Run: `cargo bench -p tawdi-bridge --bench latency`.

use std::time::{Duration, Instant};

use tawdi::TaskKind;
use tawdi::alg1::EpisodeSeeds;
use tawdi_bridge::emulator::{self, ClockMode, EmulatorConfig, Faults};
use tawdi_bridge::episode::{Actor, EpisodeSpec, run_episode};
use tawdi_bridge::link::RobotLink;
use tawdi_bridge::protocol::{self, Message, State};
use tawdi_bridge::safety::{SafetyLayer, TickInputs};
use tawdi_bridge::tasks::default_safety;
use tawdi_bridge::transport::UdpTransport;

fn percentiles(mut v: Vec<u64>) -> (u64, u64, u64) {
    v.sort_unstable();
    let n = v.len();
    (v[n / 2], v[(n * 99) / 100], v[n - 1])
}

fn emulator(task: TaskKind) -> emulator::EmulatorHandle {
    emulator::spawn(EmulatorConfig {
        bind: "127.0.0.1:0".parse().unwrap(),
        task,
        clock: ClockMode::Lockstep,
        command_timeout_ms: 10_000.0,
        session_timeout_ms: 10_000.0,
        rate_hz: None,
        fault_seed: 0,
        faults: Faults::default(),
        natnet_out: None,
    })
    .unwrap()
}

fn link(emu: &emulator::EmulatorHandle) -> RobotLink {
    RobotLink::new(Box::new(UdpTransport::connect("127.0.0.1:0".parse().unwrap(), emu.addr).unwrap()))
}

/// Back-to-back round trips: send a command, wait for the state answering it.
fn round_trips(task: TaskKind, n: usize) {
    let emu = emulator(task);
    let mut link = link(&emu);
    let ack = link.reset(1, 20, Duration::from_millis(250)).unwrap();
    let zero = vec![0.0f32; ack.action_dim as usize];
    let mut done = 0;
    let mut lat = Vec::with_capacity(n);
    while done < n {
        let t0 = Instant::now();
        let seq = link.send_command(&zero, false).unwrap();
        let p = link.poll(Some(seq), Instant::now() + Duration::from_secs(1)).unwrap();
        if p.answered {
            lat.push(t0.elapsed().as_micros() as u64);
        }
        done += 1;
        if link.latest().is_some_and(|s| s.done) {
            link.reset(done as u64, 20, Duration::from_millis(250)).unwrap();
        }
    }
    let (p50, p99, max) = percentiles(lat);
    println!("round trip, {:<10} ({n} commands): p50 {p50:>5} µs  p99 {p99:>5} µs  max {max:>6} µs", task.name());
}

/// The episode loop at a fixed rate (answers arrive within the tick).
fn control_loop(rate_hz: f64) {
    let emu = emulator(TaskKind::Excavation);
    let mut link = link(&emu);
    link.latencies_us = Some(Vec::new());
    let mut safety = SafetyLayer::new(default_safety(TaskKind::Excavation));
    let mut actor = Actor::Demonstrator(TaskKind::Excavation.scenario().demonstrators.remove(0));
    let mut spec = EpisodeSpec::new(EpisodeSeeds::collection(1, 0, 0), rate_hz);
    spec.max_steps = Some(1000);
    let o = run_episode(&mut link, &mut actor, &mut safety, None, &spec, &mut |_| {}).unwrap();
    let (p50, p99, max) = percentiles(link.latencies_us.take().unwrap());
    println!(
        "control loop at {rate_hz} Hz, excavation, {} ticks: command→state p50 {p50} µs  p99 {p99} µs  max {max} µs; overruns {}, max tick lateness {} µs",
        o.trajectory.len(),
        o.loop_stats.overruns,
        o.loop_stats.max_late_us
    );
}

fn per_op(name: &str, n: usize, mut f: impl FnMut()) {
    let start = Instant::now();
    for _ in 0..n {
        f();
    }
    println!("{name:<40} {:>8.2} µs/op", start.elapsed().as_secs_f64() * 1e6 / n as f64);
}

fn main() {
    round_trips(TaskKind::Reaching, 5000);
    round_trips(TaskKind::Excavation, 2000);
    control_loop(100.0);
    let state = Message::State(State {
        step: 1,
        frame: 1,
        obs: vec![0.123_456; 31],
        applied: vec![0.1; 3],
        command_seq: 1,
        done: false,
        achievement: None,
        timed_out: false,
    });
    let bytes = protocol::encode(1, 1, &state).unwrap();
    println!("state datagram (31 obs): {} bytes", bytes.len());
    per_op("encode state", 100_000, || {
        std::hint::black_box(protocol::encode(1, 1, &state).unwrap());
    });
    per_op("decode state", 100_000, || {
        std::hint::black_box(protocol::decode(&bytes).unwrap());
    });
    let mut safety = SafetyLayer::new(default_safety(TaskKind::Excavation));
    let obs = [0.3f32; 31];
    per_op("safety filter (3 joints)", 1_000_000, || {
        let inputs = TickInputs { obs: Some(&obs), deadman: true, fresh_sensor: true, lost_in_gap: 0 };
        std::hint::black_box(safety.filter(&[0.1, -0.2, 0.3], inputs));
    });
}
