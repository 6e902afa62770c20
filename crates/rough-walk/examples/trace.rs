//! Prints the controller's events of a walk as they happen (lift-off, first contact, touchdown,
//! tasks, fallbacks) and the outcome. With a period `EVERY` (control ticks), it also prints,
//! every `EVERY` ticks, what the stack of tasks commands beside what the simulator measures:
//! per sole, the total normal force and centre of pressure of the stack's contact forces and of
//! the simulated contact points, and the sole's roll and pitch; then the CoM, its reference and
//! the planned ZMP.
//!
//! `cargo run --release -p rough-walk --example trace -- [TERRAIN] [SEED] [DISTANCE] [EVERY]
//! [BLIND_GROUND_ERROR]`; `TERRAIN` is a generator name or a terrain spec file (`.toml`).
//! Each periodic line also has the waist task's error and reference height and walk-mpc's
//! foot heights. Environment switches: `TRACE_LANDING=T0,T1` prints every complying foot's
//! landing plan tick by tick in that window; `TRACE_JOINTS=1` adds the five joints furthest
//! from their initial angles; `TRACE_VISION=1` walks with the stereo reconstruction;
//! `TRACE_SWING=T0,T1` prints every swinging foot's landing phase, swing command and sole
//! height (estimated and true) tick by tick in that window; each first contact also prints
//! the swing command of the tick before it (its end height and time) and the sole's true
//! height and downward speed;
//! `TRACE_SENSED=1` uses the sensed stance instead of the rigid one; `TRACE_NO_LIMITS=1` leaves
//! out the joint limits and the upper-body posture, `TRACE_OPEN_LOOP=1` walk-mpc's state
//! feedback; `TRACE_NOISE_SEED=N`
//! seeds the sensor noise apart from the terrain (by default `SEED` seeds both, as in
//! `cargo xtask sim --seed` and the sweeps); `TRACE_RESEED=N` gives a terrain spec file the
//! seed `N`, as `cargo xtask sweep --reseed` does.

use nalgebra::{Isometry3, Point3};
use rough_walk::controller::ControlEvent;
use rough_walk::walk::{Goal, Walk, WalkSettings};
use sot_hqp::stack::StackOfTasks;
use walk_sim::sensors::FootContacts;
use walk_sim::terrain::TerrainSpec;

/// Total vertical force and its centre of pressure (world x-y) of point forces.
fn pressure(forces: impl Iterator<Item = (Point3<f64>, f64)>) -> (usize, f64, [f64; 2]) {
    let (mut n, mut fz, mut cop) = (0, 0.0, [0.0; 2]);
    for (p, f) in forces {
        n += 1;
        fz += f;
        cop[0] += p.x * f;
        cop[1] += p.y * f;
    }
    if fz.abs() > 1.0 {
        cop = [cop[0] / fz, cop[1] / fz];
    }
    (n, fz, cop)
}

/// The stack's unparked contacts of `frame` at `pose`: count, normal force, CoP.
fn commanded(sot: &StackOfTasks, frame: &str, pose: &Isometry3<f64>) -> (usize, f64, [f64; 2]) {
    pressure(sot.contact_names().filter_map(|name| {
        let c = sot.contact(name).ok()?;
        if sot.is_contact_parked(name) || c.frame() != frame {
            return None;
        }
        let f = sot.contact_force(name).ok()?;
        Some((pose * Point3::from(c.point()), f.z))
    }))
}

/// The simulated contact points of the foot named `foot`: count, normal force, CoP.
fn measured(contacts: &[FootContacts], foot: &str) -> (usize, f64, [f64; 2]) {
    pressure(
        contacts
            .iter()
            .filter(|c| c.foot == foot)
            .flat_map(|c| c.points.iter())
            .map(|p| (Point3::from(p.position_world), p.force_world.z)),
    )
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let mut args = std::env::args().skip(1);
    let terrain = args.next().unwrap_or_else(|| "flat".into());
    let seed: u64 = args.next().map(|s| s.parse()).transpose()?.unwrap_or(1);
    let distance: f64 = args.next().map(|s| s.parse()).transpose()?.unwrap_or(1.0);
    let every: Option<u64> = args.next().map(|s| s.parse()).transpose()?;
    let ground_error: f64 = args.next().map(|s| s.parse()).transpose()?.unwrap_or(0.0);
    // TRACE_LANDING="T0,T1": every tick in that window, each complying foot's landing plan.
    let landing_window: Option<(f64, f64)> = std::env::var("TRACE_LANDING").ok().and_then(|w| {
        let (a, b) = w.split_once(',')?;
        Some((a.parse().ok()?, b.parse().ok()?))
    });
    let urdf = concat!(env!("CARGO_MANIFEST_DIR"), "/../../models/hrp2/hrp2.urdf");
    // A generator name, or a terrain spec file (whose own seed then sets the terrain).
    let spec = if terrain.ends_with(".toml") {
        TerrainSpec::load(&terrain)?.spec
    } else {
        TerrainSpec::by_name(&terrain, seed)?
    };
    let spec = match std::env::var("TRACE_RESEED") {
        Ok(n) => spec.with_seed(n.parse()?),
        Err(_) => spec,
    };
    let mut s = WalkSettings::new(urdf, spec);
    s.goal = Goal::Distance(distance);
    // The sensor noise (the stereo images' photometric noise) from the same seed, as
    // `cargo xtask sim --seed` and the sweeps give it; `TRACE_NOISE_SEED=N` sets it apart.
    s.seed = match std::env::var("TRACE_NOISE_SEED") {
        Ok(n) => n.parse()?,
        Err(_) => seed,
    };
    // TRACE_VISION=1: with the stereo reconstruction (the blind case otherwise).
    s.vision = std::env::var("TRACE_VISION").is_ok();
    s.blind_ground_error = ground_error;
    // TRACE_SENSED=1: the sensed stance (`--sensed-stance`).
    if std::env::var("TRACE_SENSED").is_ok() {
        s.controller.rigid_stance = None;
    }
    // TRACE_NO_LIMITS=1: neither the joint limits nor the upper-body posture
    // (`--no-joint-limits --no-upper-body-posture`); TRACE_OPEN_LOOP=1: walk-mpc without
    // state feedback (`--com-feedback 0`).
    if std::env::var("TRACE_NO_LIMITS").is_ok() {
        s.controller.joint_limit_horizon = None;
        s.controller.upper_body_posture = None;
    }
    if std::env::var("TRACE_OPEN_LOOP").is_ok() {
        s.controller.walk.com_feedback = 0.0;
    }
    let frames = s.controller.frames.clone();
    // TRACE_SWING="T0,T1": every tick in that window, each swinging foot's phase and command.
    let swing_window: Option<(f64, f64)> = std::env::var("TRACE_SWING").ok().and_then(|w| {
        let (a, b) = w.split_once(',')?;
        Some((a.parse().ok()?, b.parse().ok()?))
    });
    let mut walk = Walk::new(s)?;
    let q_start = walk.sim().q().clone();
    let mut tick = 0u64;
    // Each foot's landing phase, swing command (end height, end time) and true sole height on
    // the tick before, for the first-contact line.
    let mut last_swing: [(foot_compliance::LandingPhase, f64, f64, f64); 2] = [(
        foot_compliance::LandingPhase::Stance,
        f64::NAN,
        f64::NAN,
        f64::NAN,
    ); 2];
    while walk.step()?.is_none() {
        let t = walk.sim().time();
        for e in walk.controller().events() {
            match e {
                ControlEvent::Task { .. } => {}
                ControlEvent::Touchdown(r) => {
                    let p = r.pose.translation.vector;
                    let (roll, pitch, _) = r.pose.rotation.euler_angles();
                    println!(
                        "{t:.3} touchdown {:?}: {} contacts at ({:.3}, {:.3}, {:.3}), roll {:+.1}°, pitch {:+.1}°, case {:?}",
                        r.side,
                        r.contacts,
                        p.x,
                        p.y,
                        p.z,
                        roll.to_degrees(),
                        pitch.to_degrees(),
                        r.case
                    )
                }
                ControlEvent::FirstContact { side, .. } => {
                    let i = side.index();
                    let plan = walk.controller().landing(i).plan();
                    let z = walk.controller().estimator().sole_pose(i).translation.z;
                    let target = plan.swing_plan.map_or(f64::NAN, |p| p.target_height);
                    let source = plan.swing_plan.map(|p| p.height_source);
                    println!(
                        "{t:.3} {e:?} | sole z (estimated) {z:+.4}, swing target {target:+.4} (error {:+.4}) from {source:?}",
                        target - z
                    );
                    let (phase, z_end, t_end, z_prev) = last_swing[i];
                    let z_now = walk.sim().frame_placement(&frames.soles[i])?.translation.z;
                    println!(
                        "      before contact: {phase:?} towards z {z_end:+.4} at {t_end:.3} s ({:+.3} s); true sole z {z_now:+.4}, speed {:.3} m/s",
                        t - t_end,
                        (z_prev - z_now) / walk.sim().settings().dt
                    );
                    if let Some(v) = walk.vision() {
                        let truth = walk.sim().frame_placement(&frames.soles[i])?;
                        let est = walk.controller().estimator().sole_pose(i);
                        let m = v.ground().map_offset();
                        let est_c = est.translation.vector;
                        let raw = v
                            .ground()
                            .volume()
                            .height_at(est_c.x + m.x, est_c.y + m.y)
                            .map_or(f64::NAN, |h| h.0);
                        println!(
                            "      truth sole z {:+.4}, estimated {:+.4} (drift {:+.4}); map offset {:+.4} {:+.4} {:+.4}; raw map height at the sole {raw:+.4}; ground model {:+.4}",
                            truth.translation.z,
                            est_c.z,
                            est_c.z - truth.translation.z,
                            m.x,
                            m.y,
                            m.z,
                            v.ground()
                                .height_at(est_c.x, est_c.y)
                                .map_or(f64::NAN, |h| h.0)
                        );
                    }
                }
                other => println!("{t:.3} {other:?}"),
            }
        }
        for (i, last) in last_swing.iter_mut().enumerate() {
            let plan = walk.controller().landing(i).plan();
            let z = walk.sim().frame_placement(&frames.soles[i])?.translation.z;
            *last = match plan.swing {
                foot_compliance::SwingCommand::Track(s) => {
                    (plan.phase, s.end_pose.translation.z, s.end_time, z)
                }
                _ => (plan.phase, f64::NAN, f64::NAN, z),
            };
        }
        if swing_window.is_some_and(|(t0, t1)| t >= t0 && t <= t1) {
            for i in 0..2 {
                let plan = walk.controller().landing(i).plan();
                if plan.phase == foot_compliance::LandingPhase::Stance {
                    continue;
                }
                let truth = walk.sim().frame_placement(&frames.soles[i])?.translation.z;
                let est = walk.controller().estimator().sole_pose(i).translation.z;
                let (nm, fm, _) = measured(walk.sim().foot_contacts(), &frames.sim_feet[i]);
                println!(
                    "{t:.3}   swing {i} {:?} {:?}: est z {est:+.4} truth z {truth:+.4} | sim {nm} {fm:.0} N",
                    plan.phase, plan.swing
                );
            }
        }
        if landing_window.is_some_and(|(t0, t1)| t >= t0 && t <= t1) {
            for i in 0..2 {
                let plan = walk.controller().landing(i).plan();
                if plan.phase != foot_compliance::LandingPhase::Complying {
                    continue;
                }
                let sole = &frames.soles[i];
                let pose = walk.sim().frame_placement(sole)?;
                let mut l = format!("{t:.3}   landing {sole} {:?}:", plan.reason);
                for c in plan.contacts.iter() {
                    l += &format!(" c({:+.3},{:+.3})", c.sole_point.x, c.sole_point.y);
                }
                for e in plan.extreme_tasks.iter() {
                    l += &format!(" e{}[{:+.4}->{:+.4}]", e.extreme, e.current_z, e.target_z);
                }
                let (nm, fm, _) = measured(walk.sim().foot_contacts(), &frames.sim_feet[i]);
                l += &format!(" | sim {nm} {fm:.0} N, sole z {:+.4}", pose.translation.z);
                for c in walk
                    .sim()
                    .foot_contacts()
                    .iter()
                    .filter(|c| c.foot == frames.sim_feet[i])
                {
                    for p in c.points.iter() {
                        let q = pose.inverse() * Point3::from(p.position_world);
                        l += &format!(
                            " s({:+.3},{:+.3},{:+.4} {:.0}N)",
                            q.x, q.y, q.z, p.force_world.z
                        );
                    }
                }
                println!("{l}");
            }
        }
        tick += 1;
        if every.is_none_or(|e| e == 0 || !tick.is_multiple_of(e)) {
            continue;
        }
        let (sim, ctl) = (walk.sim(), walk.controller());
        let mut line = format!("{t:.3}");
        for (sole, foot) in frames.soles.iter().zip(&frames.sim_feet) {
            let pose = sim.frame_placement(sole)?;
            let (nc, fc, pc) = commanded(ctl.stack(), sole, &pose);
            let (nm, fm, pm) = measured(sim.foot_contacts(), foot);
            let (roll, pitch, _) = pose.rotation.euler_angles();
            line += &format!(
                " | {sole}: stack {nc} {fc:4.0} N @ ({:+.3}, {:+.3}), sim {nm} {fm:4.0} N @ \
                 ({:+.3}, {:+.3}), tilt ({:+.1}, {:+.1})°",
                pc[0],
                pc[1],
                pm[0],
                pm[1],
                roll.to_degrees(),
                pitch.to_degrees()
            );
        }
        if let Ok(w) = ctl.stack().task::<sot_hqp::stack::FrameTask>("waist") {
            let e = w.error();
            line += &format!(
                " | waist err z {:+.3} roll {:+.3} pitch {:+.3} ref z {:.3} feet z {:+.3} {:+.3}",
                e[2],
                e[3],
                e[4],
                w.reference().pose.translation.z,
                ctl.reference().feet[0].z,
                ctl.reference().feet[1].z
            );
        }
        if std::env::var("TRACE_JOINTS").is_ok() {
            let m = walk.sim().model();
            let (q, q0) = (walk.sim().q(), &q_start);
            let mut d: Vec<(f64, &str)> = (1..m.joint_names().len())
                .filter_map(|j| {
                    let k = m.idx_q(j);
                    (k >= 7 && k < q.len()).then(|| (q[k] - q0[k], m.joint_names()[j].as_str()))
                })
                .collect();
            d.sort_by(|a, b| b.0.abs().total_cmp(&a.0.abs()));
            line += " | joints";
            for (dq, n) in d.iter().take(5) {
                line += &format!(" {n} {:+.2}", dq);
            }
            line += &format!(" | sim com z {:.3}", walk.sim().q()[2]);
        }
        let (com, vcom) = ctl.com();
        let r = ctl.reference();
        println!(
            "{line} | com ({:+.3}, {:+.3}, {:.3}) ref ({:+.3}, {:+.3}) zmp ({:+.3}, {:+.3}) \
             dv ({:+.3}, {:+.3})",
            com.x,
            com.y,
            com.z,
            r.com.pos[0],
            r.com.pos[1],
            r.zmp[0],
            r.zmp[1],
            vcom.x - r.com.vel[0],
            vcom.y - r.com.vel[1]
        );
    }
    println!("{:?}", walk.outcome());
    Ok(())
}
