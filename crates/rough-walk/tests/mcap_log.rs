//! The MCAP log: readable with the `mcap` crate, every channel with its expected message count,
//! messages that decode, and identical bytes for two deterministic runs.

use std::collections::BTreeMap;

use foxglove::Decode;
use foxglove::schemas::{FrameTransforms, Log, RawImage, SceneUpdate};
use rough_walk::walk::{Goal, Walk, WalkOutcome, WalkReport, WalkSettings};
use walk_sim::terrain::TerrainSpec;

/// A short flat walk; `vision`: with stereo at this latency (s).
fn short_walk(path: &std::path::Path, deterministic: bool, vision: Option<f64>) -> WalkReport {
    let urdf = concat!(env!("CARGO_MANIFEST_DIR"), "/../../models/hrp2/hrp2.urdf");
    let mut s = WalkSettings::new(urdf, TerrainSpec::by_name("flat", 3).unwrap());
    s.goal = Goal::Duration(0.8);
    s.stand_before = 0.3;
    s.stand_after = 0.3;
    s.vision = vision.is_some();
    s.vision_settings.latency = vision.unwrap_or_default();
    s.deterministic = deterministic;
    s.log = Some(path.to_path_buf());
    Walk::new(s).unwrap().run(|_| {}).unwrap()
}

/// The frames of one `/tf` message form a tree under `world` (each name once, every parent
/// known, no cycle), and composed down the tree they put the robot where it stands at the
/// start of the walk: both soles on the flat ground, the base above them.
fn check_tf_tree(tf: &FrameTransforms) {
    use nalgebra::{Isometry3, Quaternion, Translation3, UnitQuaternion};
    let mut by_child: BTreeMap<&str, (&str, Isometry3<f64>)> = BTreeMap::new();
    for t in &tf.transforms {
        let p = t.translation.as_ref().unwrap();
        let q = t.rotation.as_ref().unwrap();
        let pose = Isometry3::from_parts(
            Translation3::new(p.x, p.y, p.z),
            UnitQuaternion::from_quaternion(Quaternion::new(q.w, q.x, q.y, q.z)),
        );
        let dup = by_child.insert(&t.child_frame_id, (&t.parent_frame_id, pose));
        assert!(dup.is_none(), "{} twice in /tf", t.child_frame_id);
    }
    let in_world = |name: &str| -> Isometry3<f64> {
        let (mut pose, mut at) = (Isometry3::identity(), name);
        for _ in 0..=by_child.len() {
            if at == "world" {
                return pose;
            }
            let (parent, rel) = by_child
                .get(at)
                .unwrap_or_else(|| panic!("{at}: parent not in /tf"));
            pose = rel * pose;
            at = parent;
        }
        panic!("{name}: the chain to world has a cycle")
    };
    for name in by_child.keys() {
        in_world(name);
    }
    // A tree, not a star: a sole hangs under the base, the six leg joints and its ankle link.
    let depth = |name: &str| {
        let (mut n, mut at) = (0, name);
        while at != "world" {
            at = by_child[at].0;
            n += 1;
        }
        n
    };
    assert!(
        depth("l_sole") >= 7 && depth("r_sole") >= 7,
        "sole depth {}",
        depth("l_sole")
    );
    let (l, r, base) = (in_world("l_sole"), in_world("r_sole"), in_world("base"));
    for sole in [&l, &r] {
        assert!(
            sole.translation.z.abs() < 0.01,
            "sole at {}",
            sole.translation
        );
    }
    // HRP-2's initial stance: the soles 12 cm apart, either side of the base.
    let width = (l.translation.vector - r.translation.vector).norm();
    assert!((0.10..0.25).contains(&width), "soles {width} m apart");
    let mid_y = 0.5 * (l.translation.y + r.translation.y);
    assert!(
        (mid_y - base.translation.y).abs() < 0.01 && l.translation.y > r.translation.y,
        "soles at y {} and {}, base at {}",
        l.translation.y,
        r.translation.y,
        base.translation.y
    );
    assert!(
        (0.5..0.9).contains(&base.translation.z),
        "base at {}",
        base.translation
    );
}

fn tmp(name: &str) -> std::path::PathBuf {
    std::env::temp_dir().join(format!("rough-walk-test-{}-{name}", std::process::id()))
}

#[test]
fn log_has_every_channel_with_expected_counts_and_decodes() {
    let path = tmp("log.mcap");
    let report = short_walk(&path, false, None);
    assert_eq!(report.outcome, WalkOutcome::Completed);
    let bytes = std::fs::read(&path).unwrap();
    let ticks = (report.sim_time / 1e-3).round() as usize;
    let every = |n: usize| ticks.div_ceil(n);
    let mut counts: BTreeMap<String, usize> = BTreeMap::new();
    let mut last_time = 0;
    let mut tf_frames = 0;
    // Every link box is locked to a frame that /tf places (else Foxglove cannot draw it).
    let mut tf_children = std::collections::BTreeSet::new();
    let mut robot_frames = std::collections::BTreeSet::new();
    let mut events = Vec::new();
    for m in mcap::MessageStream::new(&bytes).unwrap() {
        let m = m.unwrap();
        *counts.entry(m.channel.topic.clone()).or_default() += 1;
        assert!(
            m.log_time <= (report.sim_time * 1e9).round() as u64 + 1,
            "log time beyond the simulated time"
        );
        last_time = last_time.max(m.log_time);
        match m.channel.topic.as_str() {
            "/tf" => {
                let tf = FrameTransforms::decode(&m.data[..]).unwrap();
                if tf_frames == 0 {
                    check_tf_tree(&tf);
                }
                tf_frames = tf.transforms.len();
                tf_children.extend(tf.transforms.into_iter().map(|t| t.child_frame_id));
            }
            "/events" => events.push(Log::decode(&m.data[..]).unwrap().message),
            "/terrain" => {
                let s = SceneUpdate::decode(&m.data[..]).unwrap();
                let tri = &s.entities[0].triangles[0];
                assert_eq!(tri.indices.len() % 3, 0);
                assert!(tri.indices.len() > 1000 && tri.points.len() == tri.colors.len());
            }
            "/robot" => {
                let scene = SceneUpdate::decode(&m.data[..]).unwrap();
                assert!(scene.entities.len() >= 20);
                robot_frames.extend(scene.entities.into_iter().map(|e| e.frame_id));
            }
            _ => {}
        }
    }
    let expect = [
        ("/tf", every(20)),
        ("/contacts", every(20)),
        ("/com", every(20)),
        ("/zmp", every(20)),
        ("/footsteps", every(100)),
        ("/robot", every(1000)),
        ("/terrain", 1),
        ("/plot/com", every(10)),
        ("/plot/forces", every(10)),
        ("/plot/tasks", every(10)),
        ("/plot/solver", every(10)),
        ("/estimator", every(10)),
        ("/timing", every(10)),
    ];
    for (topic, n) in expect {
        assert_eq!(
            counts.get(topic).copied().unwrap_or(0),
            n,
            "{topic}: {counts:?}"
        );
    }
    // Vision is off: no camera or reconstruction messages.
    assert!(!counts.contains_key("/camera/left") && !counts.contains_key("/reconstruction"));
    assert!(tf_frames >= 30, "{tf_frames} transforms");
    let unplaced: Vec<_> = robot_frames.difference(&tf_children).collect();
    assert!(
        unplaced.is_empty(),
        "link boxes on frames /tf lacks: {unplaced:?}"
    );
    assert!(
        events.iter().any(|e| e.starts_with("lift-off")),
        "{events:?}"
    );
    assert!(
        events.iter().any(|e| e.starts_with("touchdown")),
        "{events:?}"
    );
    assert_eq!(events.last().map(String::as_str), Some("walk completed"));
    // Attachments and metadata.
    let summary = mcap::Summary::read(&bytes).unwrap().unwrap();
    let names: Vec<&str> = summary
        .attachment_indexes
        .iter()
        .map(|a| a.name.as_str())
        .collect();
    assert_eq!(names, ["robot.urdf", "parameters.json"]);
    assert_eq!(summary.metadata_indexes.len(), 1);
    std::fs::remove_file(&path).ok();
}

#[test]
fn deterministic_runs_give_identical_bytes() {
    let (a, b) = (tmp("a.mcap"), tmp("b.mcap"));
    let ra = short_walk(&a, true, None);
    let rb = short_walk(&b, true, None);
    let (ba, bb) = (std::fs::read(&a).unwrap(), std::fs::read(&b).unwrap());
    assert_eq!(ra.steps.len(), rb.steps.len());
    assert!(ba.len() > 100_000);
    assert!(
        ba == bb,
        "deterministic logs differ ({} vs {} bytes)",
        ba.len(),
        bb.len()
    );
    // Without wall-clock figures there is no /timing channel.
    let topics: Vec<String> = mcap::Summary::read(&ba)
        .unwrap()
        .unwrap()
        .channels
        .values()
        .map(|c| c.topic.clone())
        .collect();
    assert!(!topics.iter().any(|t| t == "/timing"), "{topics:?}");
    std::fs::remove_file(&a).ok();
    std::fs::remove_file(&b).ok();
}

/// Image stamps minus log times of the camera channels, and the number of reconstructions.
fn image_lags(bytes: &[u8]) -> (Vec<f64>, usize) {
    let mut lags = Vec::new();
    let mut reconstructions = 0;
    for m in mcap::MessageStream::new(bytes).unwrap() {
        let m = m.unwrap();
        match m.channel.topic.as_str() {
            "/camera/left" | "/camera/right" => {
                let img = RawImage::decode(&m.data[..]).unwrap();
                assert_eq!(img.data.len(), (img.width * img.height) as usize);
                let ts = img.timestamp.unwrap();
                let stamp = ts.sec() as f64 + 1e-9 * ts.nsec() as f64;
                lags.push(m.log_time as f64 * 1e-9 - stamp);
            }
            "/reconstruction" => reconstructions += 1,
            _ => {}
        }
    }
    (lags, reconstructions)
}

/// With vision, the frames are rendered and matched on a worker thread while the loop goes on
/// and fused `latency` (0.1 s) after their capture: the log is still the same bytes run after
/// run, and each camera image is stamped with its capture, `latency` before it is logged.
#[test]
fn vision_logs_are_deterministic_and_stamp_images_at_their_capture() {
    let latency = rough_walk::vision::VisionSettings::default().latency;
    assert!(latency > 0.0);
    let (a, b) = (tmp("va.mcap"), tmp("vb.mcap"));
    let ra = short_walk(&a, true, Some(latency));
    short_walk(&b, true, Some(latency));
    assert_eq!(ra.outcome, WalkOutcome::Completed);
    let (ba, bb) = (std::fs::read(&a).unwrap(), std::fs::read(&b).unwrap());
    assert!(ba == bb, "deterministic vision logs differ");
    let (lags, reconstructions) = image_lags(&ba);
    // 5 Hz over the 1.4 s walk, from the first control cycle, the last capture fused in time.
    assert!(lags.len() >= 2 * 6, "{} images", lags.len());
    assert_eq!(lags.len(), 2 * reconstructions);
    assert!(
        lags.iter().all(|l| (l - latency).abs() < 1.5e-3),
        "{lags:?}"
    );
    // Without latency each frame is fused, and logged, in the tick of its capture.
    let c = tmp("vc.mcap");
    short_walk(&c, true, Some(0.0));
    let (lags, _) = image_lags(&std::fs::read(&c).unwrap());
    assert!(
        lags.len() >= 2 * 6 && lags.iter().all(|l| l.abs() < 1e-6),
        "{lags:?}"
    );
    for p in [a, b, c] {
        std::fs::remove_file(p).ok();
    }
}

/// Five seconds on gravel with vision: the map exists, ICP corrects every frame and its
/// pose is fused, so a float reduction whose order follows the threads' work splitting (as
/// ICP's normal equations once did) shows in the bytes; the 0.8 s walks above end before
/// ICP has a map to align with.
#[test]
fn a_gravel_walk_with_vision_gives_the_same_bytes_twice() {
    let urdf = concat!(env!("CARGO_MANIFEST_DIR"), "/../../models/hrp2/hrp2.urdf");
    let run = |path: &std::path::Path| {
        let mut s = WalkSettings::new(urdf, TerrainSpec::by_name("gravel", 5).unwrap());
        s.goal = Goal::Duration(4.0);
        s.seed = 5;
        s.vision = true;
        s.deterministic = true;
        s.log = Some(path.to_path_buf());
        let mut walk = Walk::new(s).unwrap();
        let mut corrected = false;
        while walk.step().unwrap().is_none() {
            let v = walk.vision().expect("vision on");
            corrected |= v.ground().map_offset().norm() > 0.0;
        }
        let r = walk.finish().unwrap();
        assert!(!r.steps.is_empty(), "{:?}", r.outcome);
        assert!(corrected, "ICP never corrected a pose");
    };
    let (a, b) = (tmp("ga.mcap"), tmp("gb.mcap"));
    run(&a);
    run(&b);
    let (ba, bb) = (std::fs::read(&a).unwrap(), std::fs::read(&b).unwrap());
    assert!(ba == bb, "deterministic gravel logs with vision differ");
    for p in [a, b] {
        std::fs::remove_file(p).ok();
    }
}
