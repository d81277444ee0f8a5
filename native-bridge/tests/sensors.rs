//! Must-show 8 of issue 5 (NatNet: synthetic rigid-body poses → joint angles
//! within 1e-3 rad), and the depth image → height profile on synthetic frames.

use rand::Rng;
use tawdi::rng::{rng_from_seed, symmetric_uniform, uniform};
use tawdi_bridge::depth::{self, DepthCamera, DepthError, DepthImage, ProfileConfig};
use tawdi_bridge::natnet::{self, Frame, JointModel, Quat, RigidBody, VelocityEstimator, Version};

const Y: [f64; 3] = [0.0, 1.0, 0.0];

fn random_rotation(rng: &mut impl Rng) -> Quat {
    let axis = [symmetric_uniform(rng, 1.0), symmetric_uniform(rng, 1.0), symmetric_uniform(rng, 1.0)];
    Quat::from_axis_angle(axis, uniform(rng, 0.0, std::f64::consts::PI))
}

/// A synthetic excavator: cab orientation, joint angles, and how each rigid
/// body was stuck on its link (arbitrary mounting rotations).
struct Rig {
    mounts: [Quat; 4],
}

impl Rig {
    fn frame(&self, number: i32, cab: Quat, q: [f64; 3], rng: &mut impl Rng) -> Frame {
        // world_from_link_i = world_from_link_{i-1} · R_y(q_i); body_i = link_i · mount_i.
        let mut link = cab;
        let mut bodies = Vec::new();
        for i in 0..4 {
            if i > 0 {
                link = link.times(Quat::from_axis_angle(Y, q[i - 1]));
            }
            let body = link.times(self.mounts[i]);
            bodies.push(RigidBody {
                id: [11, 12, 13, 14][i],
                position: [
                    uniform(rng, -3.0, 3.0) as f32,
                    uniform(rng, 0.0, 2.0) as f32,
                    uniform(rng, -3.0, 3.0) as f32,
                ],
                orientation: body.to_natnet(),
                mean_error: 0.0004,
                tracking_valid: true,
            });
        }
        // An unrelated body in the same frame.
        bodies.insert(
            2,
            RigidBody {
                id: 99,
                position: [0.0; 3],
                orientation: [0.0, 0.0, 0.0, 1.0],
                mean_error: 0.0,
                tracking_valid: true,
            },
        );
        Frame { frame_number: number, rigid_bodies: bodies }
    }

    fn model(&self) -> JointModel {
        // Joint i's axis in the parent body's frame: mount_{i-1}⁻¹ · y.
        let axes = [0, 1, 2].map(|i| self.mounts[i].conj().rotate(Y));
        JointModel { body_ids: [11, 12, 13, 14], axes, ..JointModel::default() }
    }
}

#[test]
fn natnet_poses_give_joint_angles_within_1e_3_rad() {
    let mut rng = rng_from_seed(8);
    let rig = Rig { mounts: [0; 4].map(|_| random_rotation(&mut rng)) };
    let mut model = rig.model();
    // Calibrate at a known pose (the excavation task's joint convention).
    let q0 = [0.3, -1.6, 0.4];
    let calib = rig.frame(0, random_rotation(&mut rng), q0, &mut rng);
    model.calibrate(&calib, q0).unwrap();
    let deg = std::f64::consts::PI / 180.0;
    let (lo, hi) = ([-30.0 * deg, -170.0 * deg, -175.0 * deg], [75.0 * deg, -15.0 * deg, 80.0 * deg]);
    let mut worst = 0.0f64;
    for k in 1..=500 {
        let q = [0, 1, 2].map(|i| uniform(&mut rng, lo[i], hi[i]));
        // The cab swings and tilts: only relative orientations matter.
        let cab = random_rotation(&mut rng);
        let version = [Version::V3_0, Version::V4_0, Version::V4_1][k % 3];
        let bytes = natnet::encode_frame(&rig.frame(k as i32, cab, q, &mut rng), version);
        let frame = natnet::decode_frame(&bytes, version).unwrap();
        assert_eq!(frame.frame_number, k as i32);
        let got = model.joint_angles(&frame).unwrap();
        for i in 0..3 {
            let err = natnet::wrap(got[i] - q[i]).abs();
            worst = worst.max(err);
            assert!(err < 1e-3, "pose {k} joint {i}: {} vs {}", got[i], q[i]);
        }
    }
    println!("NatNet → joint angles: worst error {worst:.2e} rad over 500 poses");
    // A lost body is an error, not a guess.
    let mut f = rig.frame(1, Quat::IDENTITY, q0, &mut rng);
    f.rigid_bodies.retain(|b| b.id != 13);
    assert_eq!(model.joint_angles(&f), Err(natnet::NatNetError::MissingBody(13)));
    let mut f = rig.frame(1, Quat::IDENTITY, q0, &mut rng);
    f.rigid_bodies[0].tracking_valid = false;
    assert_eq!(model.joint_angles(&f), Err(natnet::NatNetError::Untracked(11)));
}

#[test]
fn natnet_velocities_by_filtered_differencing() {
    let mut rng = rng_from_seed(3);
    let rig = Rig { mounts: [0; 4].map(|_| random_rotation(&mut rng)) };
    let mut model = rig.model();
    model.calibrate(&rig.frame(0, Quat::IDENTITY, [0.0; 3], &mut rng), [0.0; 3]).unwrap();
    let mut est = VelocityEstimator::new(Some(30.0));
    let (rate, w) = (120.0, 1.5);
    let mut worst = 0.0f64;
    for k in 0..600 {
        let t = k as f64 / rate;
        let q = [0.4 * (w * t).sin(), -1.0 + 0.3 * (w * t).cos(), 0.2 * t];
        let frame = natnet::decode_frame(
            &natnet::encode_frame(&rig.frame(k, Quat::IDENTITY, q, &mut rng), Version::V4_1),
            Version::V4_1,
        )
        .unwrap();
        let v = est.update(t, model.joint_angles(&frame).unwrap());
        let truth = [0.4 * w * (w * t).cos(), -0.3 * w * (w * t).sin(), 0.2];
        if k > 60 {
            for i in 0..3 {
                worst = worst.max((v[i] - truth[i]).abs());
            }
        }
    }
    println!("joint velocity error after settling: {worst:.4} rad/s");
    // Lag of a 30 Hz first-order filter on a 1.5 rad/s sine: ≈ A·ω·(ω·τ) ≈ 0.005.
    assert!(worst < 0.02, "{worst}");
}

fn camera() -> DepthCamera {
    let mut cam = DepthCamera::overhead(160, 120, 70f64.to_radians(), 3.0);
    cam.position = [6.5, 0.0, 2.5];
    cam
}

fn strip() -> ProfileConfig {
    ProfileConfig { columns: 25, x_min: 5.0, x_max: 8.0, y_center: 0.0, half_width: 0.06 }
}

#[test]
fn depth_profile_of_a_flat_surface_and_a_trench() {
    let cam = camera();
    let cfg = strip();
    let flat = depth::render_height_field(&cam, 160, 120, &|_| -0.6);
    let p = depth::height_profile(&cam, &flat, &cfg).unwrap();
    assert_eq!(p.len(), 25);
    assert!(p.iter().all(|h| (*h as f64 + 0.6).abs() < 1e-3), "{p:?}");
    let trench = |x: f64| -0.6 - 0.4 * (-((x - 6.5) / 0.5).powi(2)).exp();
    let img = depth::render_height_field(&cam, 160, 120, &trench);
    let p = depth::height_profile(&cam, &img, &cfg).unwrap();
    let centres = depth::column_centres(&cfg);
    let worst = p.iter().zip(&centres).map(|(h, x)| (*h as f64 - trench(*x)).abs()).fold(0.0, f64::max);
    println!("trench profile: worst error {:.1} mm", worst * 1e3);
    assert!(worst < 0.01, "{worst}");
    // The deepest column is the middle one.
    let deepest = p.iter().enumerate().min_by(|a, b| a.1.total_cmp(b.1)).unwrap().0;
    assert_eq!(deepest, 12);
}

#[test]
fn depth_holes_are_interpolated_and_bad_images_are_errors() {
    let cam = camera();
    let cfg = strip();
    let ramp = |x: f64| -0.6 + 0.1 * (x - 5.0);
    let mut img = depth::render_height_field(&cam, 160, 120, &ramp);
    // Blind out two columns' worth of pixels (no depth returned).
    for v in 0..120 {
        for u in 0..160 {
            let p = cam.world_point(u as f64, v as f64, img.data[v * 160 + u] as f64 * cam.depth_scale);
            if (6.0..6.24).contains(&p[0]) {
                img.data[v * 160 + u] = 0;
            }
        }
    }
    let p = depth::height_profile(&cam, &img, &cfg).unwrap();
    let centres = depth::column_centres(&cfg);
    for (h, x) in p.iter().zip(&centres) {
        assert!((*h as f64 - ramp(*x)).abs() < 0.005, "x {x}: {h} vs {}", ramp(*x));
    }
    let empty = DepthImage { width: 160, height: 120, data: vec![0; 160 * 120] };
    assert_eq!(depth::height_profile(&cam, &empty, &cfg), Err(DepthError::Empty));
    let wrong = DepthImage { width: 160, height: 120, data: vec![1000; 10] };
    assert!(matches!(depth::height_profile(&cam, &wrong, &cfg), Err(DepthError::Size { .. })));
}

/// The joint state of a whole episode from motion capture: the emulator
/// streams NatNet frames of its rigid bodies, the bridge decodes them into
/// joint angles and velocities and acts on those; they match the simulator's
/// own state (checked by replaying the recorded commands in-process).
#[test]
fn episode_on_motion_capture_joint_state() {
    use tawdi::TaskKind;
    use tawdi::alg1::EpisodeSeeds;
    use tawdi_bridge::emulator::{self, ClockMode, EmulatorConfig, Faults};
    use tawdi_bridge::episode::{Actor, EpisodeSpec, run_episode};
    use tawdi_bridge::link::RobotLink;
    use tawdi_bridge::natnet::MocapReceiver;
    use tawdi_bridge::safety::SafetyLayer;
    use tawdi_bridge::tasks::default_safety;
    use tawdi_bridge::transport::UdpTransport;

    let mut rx =
        MocapReceiver::bind("127.0.0.1:0".parse().unwrap(), None, Version::V4_1, JointModel::default(), None).unwrap();
    rx.frame_rate_hz = Some(10.0); // the emulator's sensor rate: 1/dt
    let emu = emulator::spawn(EmulatorConfig {
        bind: "127.0.0.1:0".parse().unwrap(),
        task: TaskKind::Excavation,
        clock: ClockMode::Lockstep,
        command_timeout_ms: 1000.0,
        session_timeout_ms: emulator::DEFAULT_SESSION_TIMEOUT_MS,
        rate_hz: None,
        fault_seed: 0,
        faults: Faults::default(),
        natnet_out: Some(rx.local_addr().unwrap()),
    })
    .unwrap();
    let t = UdpTransport::connect("127.0.0.1:0".parse().unwrap(), emu.addr).unwrap();
    let mut link = RobotLink::new(Box::new(t));
    link.set_mocap(rx);
    let mut safety = SafetyLayer::new(default_safety(TaskKind::Excavation));
    let mut actor = Actor::Demonstrator(TaskKind::Excavation.scenario().demonstrators.remove(0));
    let mut spec = EpisodeSpec::new(EpisodeSeeds::collection(3, 0, 0), 500.0);
    spec.max_steps = Some(150);
    spec.answer_timeout = Some(std::time::Duration::from_secs(1));
    let o = run_episode(&mut link, &mut actor, &mut safety, None, &spec, &mut |_| {}).unwrap();
    assert_eq!(o.trajectory.len(), 150);
    assert!(link.mocap().unwrap().accepted >= 150, "frames decoded: {}", link.mocap().unwrap().accepted);
    assert_eq!(o.latched, None);
    let r = tawdi_bridge::replay::dry_run(&o.trajectory, TaskKind::Excavation, default_safety(TaskKind::Excavation))
        .unwrap();
    println!("motion-capture joint state vs simulator: max deviation {:.2e}", r.max_obs_error);
    assert!(r.max_obs_error < 1e-3, "{r:?}");
    // The joints really moved (the comparison is not trivially zero).
    let q0 = o.trajectory.obs_at(0)[0];
    assert!((0..150).any(|t| (o.trajectory.obs_at(t)[0] - q0).abs() > 0.05));
}
