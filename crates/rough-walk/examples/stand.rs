use rough_walk::{Controller, ControllerSettings, Sensors};
use walk_sim::sim::SimSettings;
use walk_sim::terrain::Terrain;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().collect();
    let walk = args
        .get(1)
        .map(|s| s.parse::<f64>().unwrap())
        .unwrap_or(0.0);
    let gt = args.get(2).is_some_and(|s| s == "gt");
    let urdf = concat!(env!("CARGO_MANIFEST_DIR"), "/../../models/hrp2/hrp2.urdf");
    let terrain = Terrain::by_name("flat", 0)?;
    let (mut sim, _pd) = walk_sim::standing::standing_hrp2(urdf, terrain, SimSettings::default())?;
    let q0 = sim.q().as_slice().to_vec();
    let v0 = sim.v().as_slice().to_vec();
    let posture = walk_sim::standing::half_sitting(sim.model());
    let mut s = ControllerSettings::default();
    s.ground_truth_base = gt;
    if let Ok(tv) = std::env::var("TV") {
        s.estimator.velocity_time_constant = tv.parse().unwrap();
    }
    let mut ctl = Controller::new(sim.model(), &q0, &v0, &posture, s)?;
    let ground = foot_compliance::FlatGround::new(0.0);
    let mut enc = sim.encoders();
    let start = std::time::Instant::now();
    for k in 0..8000 {
        let t = k as f64 * 1e-3;
        if k == 1000 && walk > 0.0 {
            ctl.set_command(walk_mpc::VelocityCommand::new(walk, 0.0, 0.0))?;
        }
        sim.read_encoders(&mut enc);
        let imu = sim.imu().unwrap();
        let q = sim.q().as_slice().to_vec();
        let v = sim.v().as_slice().to_vec();
        let sensors = Sensors {
            encoders: &enc,
            imu: &imu,
            feet: sim.foot_contacts(),
            ground_truth: Some((&q, &v)),
        };
        let tau = ctl.step(t, &sensors, &ground)?.to_vec();
        let tau_ref = &tau;
        for e in ctl.events() {
            println!("{t:.3} {e:?}");
        }
        sim.step(&tau)?;
        if (6000..6250).contains(&k) && k % 5 == 0 {
            let b = sim.base_pose();
            let ev = ctl.estimator().v();
            let tv = sim.v();
            let f: Vec<f64> = sim
                .foot_contacts()
                .iter()
                .map(|c| c.total_force_world().z)
                .collect();
            println!(
                "  {t:.3} z={:.3} vtrue=({:.3},{:.3},{:.3}) vest=({:.3},{:.3},{:.3}) w=({:.3},{:.3}) f={:?} tau_max={:.0} imu_a={:?}",
                b.position.z,
                tv[0],
                tv[1],
                tv[2],
                ev[0],
                ev[1],
                ev[2],
                tv[3],
                ev[3],
                f,
                tau.iter().fold(0.0f64, |a, x| a.max(x.abs())),
                imu.linear_acceleration.as_slice()
            );
        }
        if (1600..1600).contains(&k) && k % 50 == 0 {
            let sp = sim.frame_placement("l_sole")?;
            let plan = ctl.landing(0).plan();
            println!(
                "  {t:.3} sole=({:.3},{:.3},{:.3}) swing={:?} viol={:?}",
                sp.translation.x,
                sp.translation.y,
                sp.translation.z,
                match plan.swing {
                    foot_compliance::SwingCommand::Track(s) => Some((
                        s.end_pose.translation.vector.x,
                        s.end_pose.translation.vector.y,
                        s.end_pose.translation.vector.z,
                        s.end_time
                    )),
                    _ => None,
                },
                ctl.stack()
                    .output()
                    .levels
                    .iter()
                    .map(|l| l.violation_sq)
                    .collect::<Vec<_>>()
            );
        }
        if k % 250 == 0 {
            let b = sim.base_pose();
            let (c, _) = ctl.com();
            let est = ctl.estimator().position();
            println!(
                "t={t:.2} base=({:.3},{:.3},{:.3}) est=({:.3},{:.3},{:.3}) com=({:.3},{:.3},{:.3}) ref=({:.3},{:.3}) status={:?} nc={} phases={:?}/{:?}",
                b.position.x,
                b.position.y,
                b.position.z,
                est.x,
                est.y,
                est.z,
                c.x,
                c.y,
                c.z,
                ctl.reference().com.pos[0],
                ctl.reference().com.pos[1],
                ctl.status(),
                sim.num_contacts(),
                ctl.landing_phase(0),
                ctl.landing_phase(1)
            );
        }
        if sim.base_pose().position.z < 0.4 {
            println!("FELL at {t}");
            break;
        }
    }
    println!("wall {:?}", start.elapsed());
    Ok(())
}
