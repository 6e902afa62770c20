//! The model of Eq. (9)-(12): prediction matrices against simulation and closed forms, and the
//! cart-table identity at the control rate.
mod common;
use common::*;
use walk_mpc::lipm::{AxisState, Prediction};
use walk_mpc::*;

#[test]
fn prediction_matrices_match_simulating_eq9() {
    let (n, t, zc, g) = (16, 0.1, 0.814, 9.81);
    let p = Prediction::new(n, t, zc, g).unwrap();
    let x0 = AxisState {
        pos: 0.1,
        vel: -0.3,
        acc: 0.7,
    };
    let jerk: Vec<f64> = (0..n).map(|i| ((i * 7919) % 13) as f64 - 6.0).collect();
    let mut s = x0;
    let dot = |a: &[f64], b: &[f64]| a.iter().zip(b).map(|(x, y)| x * y).sum::<f64>();
    let st = [x0.pos, x0.vel, x0.acc];
    for i in 0..n {
        s = s.integrate(jerk[i], t);
        let pos = dot(p.pps(i), &st) + dot(p.ppu(i), &jerk);
        let vel = dot(p.pvs(i), &st) + dot(p.pvu(i), &jerk);
        let acc = dot(p.pas(i), &st) + dot(p.pau(i), &jerk);
        let zmp = dot(p.pzs(i), &st) + dot(p.pzu(i), &jerk);
        assert!((pos - s.pos).abs() < 1e-12, "pos {i}");
        assert!((vel - s.vel).abs() < 1e-12, "vel {i}");
        assert!((acc - s.acc).abs() < 1e-12, "acc {i}");
        assert!((zmp - (s.pos - zc / g * s.acc)).abs() < 1e-12, "zmp {i}");
    }
}

#[test]
fn prediction_matrices_match_the_closed_forms() {
    let (n, t, zc, g) = (16, 0.1, 0.814, 9.81);
    let p = Prediction::new(n, t, zc, g).unwrap();
    for i in 0..n {
        let k = (i + 1) as f64; // sample k+1+i ↔ row i
        // P_vs row: [0, 1, kT]; P_zs row: [1, kT, k²T²/2 − z_c/g] (Eq. 11-12).
        let v = p.pvs(i);
        assert!(v[0] == 0.0 && v[1] == 1.0 && (v[2] - k * t).abs() < 1e-14);
        let z = p.pzs(i);
        assert!((z[0] - 1.0).abs() < 1e-15 && (z[1] - k * t).abs() < 1e-14);
        assert!((z[2] - (k * k * t * t / 2.0 - zc / g)).abs() < 1e-14);
        for j in 0..n {
            let (vu, zu) = (p.pvu(i)[j], p.pzu(i)[j]);
            if j > i {
                assert_eq!((vu, zu), (0.0, 0.0));
                continue;
            }
            let d = (i - j) as f64;
            // P_vu(i, j) = (1 + 2(i − j)) T²/2: the printed corner (1 + 2N) is a typo.
            assert!((vu - (1.0 + 2.0 * d) * t * t / 2.0).abs() < 1e-15);
            let want = (1.0 + 3.0 * d + 3.0 * d * d) * t * t * t / 6.0 - t * zc / g;
            assert!((zu - want).abs() < 1e-15, "P_zu({i},{j})");
        }
    }
    // Corner of P_vu: (1 + 2(N − 1)) T²/2, not (1 + 2N) T²/2.
    assert!((p.pvu(n - 1)[0] - (1.0 + 2.0 * (n as f64 - 1.0)) * t * t / 2.0).abs() < 1e-15);
    assert!(Prediction::new(0, t, zc, g).is_err());
    assert!(Prediction::new(n, f64::NAN, zc, g).is_err());
}

/// The CoM/ZMP pair at 1 kHz obeys x_z = x − z_c ẍ / g with ẍ from finite differences of the
/// position output (so the identity is checked on the trajectory, not on its formula), and the
/// velocity output is the derivative of the position output.
#[test]
fn cart_table_identity_holds_at_the_control_rate() {
    let cfg = WalkConfig::default();
    let mut pg = mpc(cfg.clone());
    pg.set_command(VelocityCommand::new(0.25, 0.03, 0.1))
        .unwrap();
    let log = run(&mut pg, 8.0, |_, _| {});
    let h = cfg.control_period;
    let hg = cfg.com_height / cfg.gravity;
    let mut worst = [0.0f64; 2];
    let mut checked = 0;
    for w in log.refs.windows(3) {
        // Between MPC iterations the jerk is constant and the position a cubic, for which the
        // central differences are exact; skip the windows that straddle an iteration.
        if w[0].status.iterations != w[2].status.iterations {
            continue;
        }
        checked += 1;
        for ax in 0..2 {
            let (a, b, c) = (w[0].com.pos[ax], w[1].com.pos[ax], w[2].com.pos[ax]);
            let acc = (a - 2.0 * b + c) / (h * h);
            let vel = (c - a) / (2.0 * h);
            worst[0] = worst[0].max((w[1].zmp[ax] - (b - hg * acc)).abs());
            worst[1] = worst[1].max((w[1].com.vel[ax] - vel).abs());
        }
    }
    assert!(checked > 7000);
    assert!(worst[0] < 1e-7, "ZMP identity off by {}", worst[0]);
    // The central difference of velocity is exact up to h²/6 · jerk.
    assert!(worst[1] < 1e-5, "velocity off by {}", worst[1]);
    for r in &log.refs {
        assert_eq!(r.com.height, cfg.com_height);
    }
}
