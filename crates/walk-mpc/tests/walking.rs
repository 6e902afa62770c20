//! Closed-loop walks of the pattern generator, checked at the control rate (1 kHz).
mod common;
use common::*;
use walk_mpc::*;

/// The security margin holds at every tick up to rounding.
const ZMP_TOL: f64 = 1e-9;

fn forward(v: VelocityCommand, seconds: f64) -> (WalkConfig, Log) {
    let cfg = WalkConfig::default();
    let mut pg = mpc(cfg.clone());
    assert_eq!(pg.set_command(v).unwrap(), CommandStatus::Accepted);
    let log = run(&mut pg, seconds, |_, _| {});
    (cfg, log)
}

#[test]
fn zmp_stays_in_support_over_twenty_steps_at_1khz() {
    let (_, log) = forward(VelocityCommand::new(0.25, 0.0, 0.0), 18.0);
    assert!(log.touchdowns.len() >= 20, "{} steps", log.touchdowns.len());
    assert!(
        log.max_violation <= ZMP_TOL,
        "ZMP {} m outside",
        log.max_violation
    );
    assert!(all_solved(&log));
}

#[test]
fn mean_velocity_tracks_forward_lateral_and_turning_commands() {
    // Forward and lateral: mean CoM velocity over whole gait cycles (two steps).
    for cmd in [
        VelocityCommand::new(0.2, 0.0, 0.0),
        VelocityCommand::new(0.0, 0.06, 0.0),
    ] {
        let (_, log) = forward(cmd, 14.0);
        let n = log.touchdowns.len();
        let i0 = 4;
        let i1 = i0 + 2 * ((n - 1 - i0) / 2);
        let v = mean_velocity(&log, i0, i1);
        let want = [cmd.vx, cmd.vy];
        let err = ((v[0] - want[0]).powi(2) + (v[1] - want[1]).powi(2)).sqrt();
        let speed = (want[0].powi(2) + want[1].powi(2)).sqrt();
        assert!(err <= 0.05 * speed, "command {cmd:?}: mean velocity {v:?}");
        assert!(
            log.max_violation <= ZMP_TOL,
            "{cmd:?}: {}",
            log.max_violation
        );
    }
    // Turning while walking: yaw rate from the footprints, speed along the arc.
    let cmd = VelocityCommand::new(0.15, 0.0, 0.2);
    let (_, log) = forward(cmd, 16.0);
    let n = log.touchdowns.len();
    let (i0, i1) = (4, 4 + 2 * ((n - 5) / 2));
    let (t0, t1) = (log.touchdowns[i0].0, log.touchdowns[i1].0);
    let yaw_rate = (log.touchdowns[i1].2.yaw - log.touchdowns[i0].2.yaw) / (t1 - t0);
    assert!(
        (yaw_rate - cmd.omega).abs() <= 0.05 * cmd.omega,
        "yaw rate {yaw_rate}"
    );
    let mut path = 0.0;
    let mut prev: Option<[f64; 2]> = None;
    for r in log.refs.iter().filter(|r| r.time >= t0 && r.time <= t1) {
        if let Some(p) = prev {
            path += ((r.com.pos[0] - p[0]).powi(2) + (r.com.pos[1] - p[1]).powi(2)).sqrt();
        }
        prev = Some(r.com.pos);
    }
    // The CoM sways sideways, so its path is a little longer than the arc; compare the chord
    // of whole cycles instead, corrected to the arc of the turn.
    let v = mean_velocity(&log, i0, i1);
    let dth = cmd.omega * (t1 - t0);
    let chord_to_arc = (dth / 2.0) / (dth / 2.0).sin();
    let speed = (v[0].hypot(v[1])) * chord_to_arc;
    assert!(
        (speed - cmd.vx).abs() <= 0.05 * cmd.vx,
        "speed {speed} (path {path})"
    );
    assert!(log.max_violation <= ZMP_TOL);
}

#[test]
fn footsteps_alternate_and_respect_reachability() {
    for cmd in [
        VelocityCommand::new(0.3, 0.0, 0.0),
        VelocityCommand::new(0.1, 0.05, 0.0),
        VelocityCommand::new(0.1, 0.0, -0.3),
        VelocityCommand::new(-0.15, 0.0, 0.0),
    ] {
        let (cfg, log) = forward(cmd, 10.0);
        let mut feet = [log.refs[0].feet[0], log.refs[0].feet[1]];
        let mut last: Option<Side> = None;
        assert!(log.touchdowns.len() >= 8);
        for &(_, side, pose) in &log.touchdowns {
            if let Some(l) = last {
                assert_ne!(l, side, "{cmd:?}: same foot twice");
            }
            let support = feet[side.other().index()];
            assert!(
                cfg.reachability.contains(&support, side, &pose, 1e-6),
                "{cmd:?}: {side:?} step to {pose:?} from {support:?}"
            );
            feet[side.index()] = pose;
            last = Some(side);
        }
        assert!(
            log.max_violation <= ZMP_TOL,
            "{cmd:?}: {}",
            log.max_violation
        );
    }
}

#[test]
fn stop_command_ends_in_centred_standstill() {
    let cfg = WalkConfig::default();
    let mut pg = mpc(cfg.clone());
    pg.set_command(VelocityCommand::new(0.25, 0.0, 0.1))
        .unwrap();
    let log = run(&mut pg, 12.0, |t, pg| {
        if (t - 6.0).abs() < 1e-6 {
            pg.set_command(VelocityCommand::default()).unwrap();
        }
    });
    let r = log.refs.last().unwrap();
    assert_eq!(r.support.kind, SupportKind::Standing);
    assert_eq!(r.n_steps, 0);
    let mid = [
        (r.feet[0].x + r.feet[1].x) / 2.0,
        (r.feet[0].y + r.feet[1].y) / 2.0,
    ];
    let dz = (r.zmp[0] - mid[0]).hypot(r.zmp[1] - mid[1]);
    let dc = (r.com.pos[0] - mid[0]).hypot(r.com.pos[1] - mid[1]);
    assert!(
        dz < 5e-3 && dc < 5e-3,
        "ZMP {dz} m, CoM {dc} m from the centre"
    );
    assert!(r.com.vel[0].hypot(r.com.vel[1]) < 1e-3);
    assert!(log.max_violation <= ZMP_TOL);
    // It stopped within a few steps of the command.
    let after = log.touchdowns.iter().filter(|t| t.0 > 6.0).count();
    assert!(after <= 4, "{after} steps to stop");
    assert!(all_solved(&log));
}

#[test]
fn sudden_command_changes_stay_feasible() {
    let cfg = WalkConfig::default();
    let mut pg = mpc(cfg.clone());
    let schedule = [
        (0.0, VelocityCommand::new(0.3, 0.0, 0.0)),
        (5.0, VelocityCommand::new(-0.15, 0.0, 0.0)),
        (9.0, VelocityCommand::new(0.0, 0.0, 0.3)),
        (13.0, VelocityCommand::new(0.0, -0.08, 0.0)),
        (16.0, VelocityCommand::new(0.2, 0.05, -0.2)),
    ];
    let log = run(&mut pg, 20.0, |t, pg| {
        for (ts, c) in schedule {
            if (t - ts).abs() < 1e-6 {
                assert_eq!(pg.set_command(c).unwrap(), CommandStatus::Accepted);
            }
        }
    });
    assert!(all_solved(&log));
    assert!(log.max_violation <= ZMP_TOL, "{}", log.max_violation);
    // Turning in place turned: the heading changed by about ω·4 s.
    let yaw = |t: f64| log.refs.iter().find(|r| r.time >= t).unwrap().waist_yaw;
    assert!(
        (yaw(13.0) - yaw(9.0)) > 0.8,
        "turned {}",
        yaw(13.0) - yaw(9.0)
    );
}

#[test]
fn infeasible_request_is_clamped_with_a_status() {
    let cfg = WalkConfig::default();
    let mut pg = mpc(cfg.clone());
    let (_, hi) = pg.velocity_limits();
    let st = pg.set_command(VelocityCommand::new(1.5, 0.0, 0.0)).unwrap();
    let CommandStatus::Clamped { applied, requested } = st else {
        panic!("not clamped: {st:?}")
    };
    assert_eq!(requested.vx, 1.5);
    assert!(applied.vx <= hi.vx + 1e-12 && applied.vx > 0.3);
    let log = run(&mut pg, 10.0, |_, _| {});
    assert!(matches!(
        log.refs.last().unwrap().status.command,
        CommandStatus::Clamped { .. }
    ));
    assert!(all_solved(&log));
    assert!(log.max_violation <= ZMP_TOL);
    let v = mean_velocity(&log, 4, 10);
    assert!(
        (v[0] - applied.vx).abs() < 0.05 * applied.vx,
        "{v:?} vs {applied:?}"
    );
    // Non-finite commands are errors, not panics.
    assert!(matches!(
        pg.set_command(VelocityCommand::new(f64::NAN, 0.0, 0.0)),
        Err(WalkError::NonFinite { .. })
    ));
}

fn external_cfg() -> WalkConfig {
    WalkConfig::default().with_touchdown(TouchdownMode::External)
}

#[test]
fn late_touchdown_is_absorbed_by_replanning() {
    let cfg = external_cfg();
    let mut pg = mpc(cfg.clone());
    pg.set_command(VelocityCommand::new(0.2, 0.0, 0.0)).unwrap();
    // The 4th step lands 0.1 s late (and the 7th 0.05 s early).
    let mut driver = external_touchdowns(
        |k| match k {
            3 => 0.1,
            6 => -0.05,
            _ => 0.0,
        },
        |_, p| p,
    );
    let log = run(&mut pg, 12.0, |t, pg| driver(t, pg));
    assert!(log.touchdowns.len() >= 12);
    assert!(all_solved(&log));
    assert!(log.max_violation <= ZMP_TOL, "{}", log.max_violation);
    // The support switch followed the real touchdown: the late step's single support lasted
    // 0.8 s instead of 0.7 s.
    let d = log.touchdowns[3].0 - log.touchdowns[2].0;
    assert!((d - 0.9).abs() < 2e-3, "{d}");
    let d = log.touchdowns[6].0 - log.touchdowns[5].0;
    assert!((d - 0.75).abs() < 2e-3, "{d}");
}

#[test]
fn high_shifted_rotated_touchdown_is_absorbed() {
    let cfg = external_cfg();
    let mut pg = mpc(cfg.clone());
    pg.set_command(VelocityCommand::new(0.2, 0.0, 0.0)).unwrap();
    let mut driver = external_touchdowns(
        |_| 0.0,
        |k, mut p| {
            if k == 3 {
                p.z += 0.02; // 2 cm higher
                p.x += 0.02; // 2 cm further
                p.yaw += 0.1; // rotated
            }
            p
        },
    );
    let log = run(&mut pg, 10.0, |t, pg| driver(t, pg));
    assert!(all_solved(&log));
    // The ZMP check uses the landed (rotated) foot.
    assert!(log.max_violation <= ZMP_TOL, "{}", log.max_violation);
    let landed = log.touchdowns[3].2;
    assert!((landed.z - 0.02).abs() < 1e-12 && (landed.yaw - 0.1).abs() < 1e-9);
    // The next step is planned from the landed pose: reachable from it, at its height.
    let next = log.touchdowns[4].2;
    assert!(
        cfg.reachability
            .contains(&landed, log.touchdowns[4].1, &next, 1e-6)
    );
    assert!((next.z - 0.02).abs() < 1e-12);
}

#[test]
fn bad_inputs_are_typed_errors() {
    let cfg = WalkConfig::default().with_horizon(1);
    assert!(matches!(
        HerdtMpc::new(
            cfg,
            walk_mpc::solver::ClarabelSolver::default(),
            0.0,
            0.0,
            0.0
        ),
        Err(WalkError::InvalidConfig { .. })
    ));
    let cfg = WalkConfig::default().with_security_margin(0.08);
    assert!(matches!(
        HerdtMpc::new(
            cfg,
            walk_mpc::solver::ClarabelSolver::default(),
            0.0,
            0.0,
            0.0
        ),
        Err(WalkError::InvalidConfig { .. })
    ));
    let mut pg = mpc(external_cfg());
    let td = Touchdown {
        side: Side::Left,
        pose: FootPose::default(),
    };
    assert!(matches!(
        pg.touchdown(td),
        Err(WalkError::UnexpectedTouchdown { .. })
    ));
    let td = Touchdown {
        side: Side::Left,
        pose: FootPose::new(f64::NAN, 0.0, 0.0, 0.0),
    };
    assert!(matches!(pg.touchdown(td), Err(WalkError::NonFinite { .. })));
}

#[test]
fn impossible_landing_is_reported_not_a_panic() {
    // The swing foot "lands" 0.6 m away sideways, far outside where the CoM can be caught:
    // the QPs become infeasible; the generator reports it (and follows its last plan) instead
    // of panicking, on both runtime solvers.
    fn check<S: SizedQpSolver>() {
        let mut pg = HerdtMpc::<S>::standing(external_cfg(), 0.0, 0.0, 0.0).unwrap();
        pg.set_command(VelocityCommand::new(0.2, 0.0, 0.0)).unwrap();
        let mut driver = external_touchdowns(
            |_| 0.0,
            |k, mut p| {
                if k == 2 {
                    p.y += 0.6 * p.y.signum();
                }
                p
            },
        );
        let mut failed = 0;
        for _ in 0..4000 {
            let t = pg.reference().time;
            driver(t, &mut pg);
            let r = *pg.tick().unwrap();
            if r.status.fallback {
                failed += 1;
                assert_ne!(r.status.qp.status, QpStatus::Solved);
            }
            assert!(r.com.pos.iter().all(|v| v.is_finite()));
        }
        assert!(failed > 0, "an impossible landing went unnoticed");
    }
    check::<walk_mpc::solver::HqpSolver>();
    check::<walk_mpc::solver::DualActiveSetSolver>();
}

/// Durations of the single and double supports of a log, in order (s).
fn phase_durations(log: &Log) -> (Vec<f64>, Vec<f64>) {
    let (mut single, mut double) = (Vec::new(), Vec::new());
    let mut start = 0.0;
    let mut prev: Option<SupportKind> = None;
    for r in &log.refs {
        let kind = r.support.kind;
        let same = matches!(
            (prev, kind),
            (Some(SupportKind::Single { .. }), SupportKind::Single { .. })
                | (Some(SupportKind::Double { .. }), SupportKind::Double { .. })
        );
        if !same {
            match prev {
                Some(SupportKind::Single { .. }) => single.push(r.time - start),
                Some(SupportKind::Double { .. }) => double.push(r.time - start),
                _ => {}
            }
            start = r.time;
        }
        prev = Some(kind);
    }
    (single, double)
}

/// Counts the double supports a walk enters.
#[derive(Default)]
struct DoubleSupports {
    count: usize,
    inside: bool,
}

impl DoubleSupports {
    /// The number of the double support `pg` has just entered (1 for the first), if it has.
    fn entered(&mut self, pg: &Mpc) -> Option<usize> {
        let double = matches!(pg.reference().support.kind, SupportKind::Double { .. });
        let entered = double && !self.inside;
        self.inside = double;
        if entered {
            self.count += 1;
            Some(self.count)
        } else {
            None
        }
    }
}

#[test]
fn the_next_single_support_can_be_shortened() {
    // External touchdowns at the planned times; the single support after the 3rd double
    // support is set to 0.4 s when that double support begins, the others keep 0.7 s.
    let cfg = external_cfg();
    let mut pg = mpc(cfg.clone());
    pg.set_command(VelocityCommand::new(0.2, 0.0, 0.0)).unwrap();
    let mut driver = external_touchdowns(|_| 0.0, |_, p| p);
    let mut doubles = DoubleSupports::default();
    let log = run(&mut pg, 6.0, |t, pg| {
        driver(t, pg);
        if doubles.entered(pg) == Some(3) {
            pg.set_next_single_support(Some(0.4)).unwrap();
            assert!((pg.next_single_support() - 0.4).abs() < 1e-12);
        }
    });
    assert!(all_solved(&log));
    assert!(log.max_violation <= ZMP_TOL, "{}", log.max_violation);
    let (single, _) = phase_durations(&log);
    assert!(single.len() >= 5, "{single:?}");
    for (k, d) in single.iter().enumerate() {
        let want = if k == 2 { 0.4 } else { 0.7 };
        assert!(
            (d - want).abs() < 2e-3,
            "single support {k}: {d} s ({single:?})"
        );
    }
    // The setting was used once; out of range values are errors and change nothing.
    assert!((pg.next_single_support() - 0.7).abs() < 1e-12);
    for bad in [f64::NAN, 0.1, 0.8] {
        assert!(pg.set_next_single_support(Some(bad)).is_err(), "{bad}");
    }
    assert!((pg.next_single_support() - 0.7).abs() < 1e-12);
}

#[test]
fn a_held_double_support_lasts_until_released() {
    let cfg = external_cfg();
    let mut pg = mpc(cfg.clone());
    pg.set_command(VelocityCommand::new(0.2, 0.0, 0.0)).unwrap();
    let mut driver = external_touchdowns(|_| 0.0, |_, p| p);
    // Hold the 2nd double support after a touchdown for 0.5 s (0.1 s nominal).
    let mut entered: Option<f64> = None;
    let mut doubles = DoubleSupports::default();
    let log = run(&mut pg, 6.0, |t, pg| {
        driver(t, pg);
        if doubles.entered(pg) == Some(3) {
            pg.hold_double_support(true);
            entered = Some(t);
        }
        if let Some(t0) = entered
            && t - t0 >= 0.5 - 1e-9
            && pg.double_support_held()
        {
            pg.hold_double_support(false);
        }
    });
    assert!(all_solved(&log));
    assert!(log.max_violation <= ZMP_TOL, "{}", log.max_violation);
    let (single, double) = phase_durations(&log);
    // The start double support, then the ones after touchdowns: the held one is the 3rd.
    assert!(double.len() >= 5, "{double:?}");
    for (k, d) in double.iter().enumerate().skip(1) {
        let want = if k == 2 { 0.5 } else { cfg.double_support };
        assert!(
            (d - want).abs() < 2e-3,
            "double support {k}: {d} s ({double:?})"
        );
    }
    assert!(single.iter().all(|d| (d - 0.7).abs() < 2e-3), "{single:?}");
}

#[test]
fn state_feedback_starts_the_next_plan_part_of_the_way_to_the_measured_com() {
    // Two identical walks; one is told, just before an MPC iteration, of a CoM 2 cm ahead and
    // 1 cm aside of its plan, moving 5 cm/s faster. With gain g its plan then starts that
    // share of the way there (one control tick later: + g Δv dt); with 0 nothing changes.
    let (dp, dv) = ([0.02, -0.01], [0.05, 0.0]);
    for g in [0.0, 0.3, 1.0] {
        let cfg = WalkConfig::default().with_com_feedback(g);
        let dt = cfg.control_period;
        let (mut a, mut b) = (mpc(cfg.clone()), mpc(cfg));
        for pg in [&mut a, &mut b] {
            pg.set_command(VelocityCommand::new(0.2, 0.0, 0.0)).unwrap();
            for _ in 0..1050 {
                pg.tick().unwrap();
            }
        }
        // `b` runs one tick ahead to show which tick of `a` iterates.
        let mut iterations = b.reference().status.iterations;
        loop {
            let next = b.tick().unwrap().status.iterations;
            if next > iterations {
                break;
            }
            iterations = next;
            a.tick().unwrap();
        }
        let planned = a.reference().com;
        let pos = [0, 1].map(|k| planned.pos[k] + dp[k]);
        let vel = [0, 1].map(|k| planned.vel[k] + dv[k]);
        a.observe_com(pos, vel).unwrap();
        let after = a.tick().unwrap().com;
        let open = b.reference().com;
        assert_eq!(
            a.reference().status.iterations,
            b.reference().status.iterations
        );
        for k in 0..2 {
            let want_p = g * (dp[k] + dv[k] * dt);
            let got_p = after.pos[k] - open.pos[k];
            assert!(
                (got_p - want_p).abs() < 1e-6,
                "g {g}, axis {k}: Δx {got_p} against {want_p}"
            );
            let got_v = after.vel[k] - open.vel[k];
            assert!(
                (got_v - g * dv[k]).abs() < 1e-3,
                "g {g}, axis {k}: Δv {got_v}"
            );
        }
    }
    // A measurement that is not finite is refused.
    let mut pg = mpc(WalkConfig::default().with_com_feedback(0.3));
    assert!(pg.observe_com([f64::NAN, 0.0], [0.0; 2]).is_err());
    assert!(
        WalkConfig::default()
            .with_com_feedback(1.5)
            .validate()
            .is_err()
    );
}
