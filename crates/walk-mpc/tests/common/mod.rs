#![allow(dead_code)]
use walk_mpc::geometry::{HalfPlane, hull_edges};
use walk_mpc::solver::ClarabelSolver;
use walk_mpc::*;

/// The scenarios run on the default solver (the warm-started dual active set).
pub type Mpc = DefaultMpc;

pub fn mpc(cfg: WalkConfig) -> Mpc {
    DefaultMpc::standing(cfg, 0.0, 0.0, 0.0).unwrap()
}

/// The reference: the same generator on clarabel.
pub fn mpc_clarabel(cfg: WalkConfig) -> HerdtMpc<ClarabelSolver> {
    HerdtMpc::new(cfg, ClarabelSolver::default(), 0.0, 0.0, 0.0).unwrap()
}

/// Signed distance of the ZMP outside the true support polygon shrunk by the margin.
pub fn zmp_violation(cfg: &WalkConfig, r: &WalkReference) -> f64 {
    let m = cfg.security_margin;
    match r.support.kind {
        SupportKind::Single { support } => cfg
            .foot
            .absolute_edges(&r.feet[support.index()], m)
            .iter()
            .map(|h| h.violation(r.zmp))
            .fold(f64::NEG_INFINITY, f64::max),
        _ => {
            let mut e = [HalfPlane::default(); 16];
            let n = hull_edges(&cfg.foot, &r.feet[0], &r.feet[1], m, &mut e);
            e[..n]
                .iter()
                .map(|h| h.violation(r.zmp))
                .fold(f64::NEG_INFINITY, f64::max)
        }
    }
}

#[derive(Default, Debug)]
pub struct Log {
    pub refs: Vec<WalkReference>,
    pub touchdowns: Vec<(f64, Side, FootPose)>,
    pub max_violation: f64,
}

/// Runs `seconds` of walking; `on_tick(t, pg)` may change the command or report touchdowns.
pub fn run(pg: &mut Mpc, seconds: f64, mut on_tick: impl FnMut(f64, &mut Mpc)) -> Log {
    let mut log = Log {
        max_violation: f64::NEG_INFINITY,
        ..Default::default()
    };
    let cfg = pg.config().clone();
    let ticks = (seconds / cfg.control_period).round() as usize;
    let mut prev_kind = pg.reference().support.kind;
    for _ in 0..ticks {
        let t = pg.reference().time;
        on_tick(t, pg);
        let r = *pg.tick().unwrap();
        log.max_violation = log.max_violation.max(zmp_violation(&cfg, &r));
        if let (
            SupportKind::Single { support },
            SupportKind::Double { .. } | SupportKind::Standing,
        ) = (prev_kind, r.support.kind)
        {
            let side = support.other();
            log.touchdowns.push((r.time, side, r.feet[side.index()]));
        }
        prev_kind = r.support.kind;
        log.refs.push(r);
    }
    log
}

/// Mean CoM velocity (world) between the `i0`-th and `i1`-th touchdowns.
pub fn mean_velocity(log: &Log, i0: usize, i1: usize) -> [f64; 2] {
    let at = |t: f64| {
        log.refs
            .iter()
            .find(|r| r.time >= t - 1e-9)
            .unwrap()
            .com
            .pos
    };
    let (t0, t1) = (log.touchdowns[i0].0, log.touchdowns[i1].0);
    let (p0, p1) = (at(t0), at(t1));
    [(p1[0] - p0[0]) / (t1 - t0), (p1[1] - p0[1]) / (t1 - t0)]
}

/// Every MPC iteration solved (no fallback).
pub fn all_solved(log: &Log) -> bool {
    log.refs
        .iter()
        .all(|r| r.status.qp.status == QpStatus::Solved && !r.status.fallback)
}

/// Touchdown driver for `TouchdownMode::External`: lands the swing foot `delay(k)` seconds
/// after its planned time (negative: early) at the planned pose modified by `modify(k, pose)`,
/// `k` counting touchdowns.
pub fn external_touchdowns<S: QpSolver>(
    mut delay: impl FnMut(usize) -> f64,
    mut modify: impl FnMut(usize, FootPose) -> FootPose,
) -> impl FnMut(f64, &mut HerdtMpc<S>) {
    let mut k = 0usize;
    move |_t, pg: &mut HerdtMpc<S>| {
        let r = *pg.reference();
        if let SupportKind::Single { support } = r.support.kind {
            let d = r.support.duration.unwrap();
            if r.support.time_in_phase >= d + delay(k) - 1e-9 {
                let pose = modify(k, r.steps[0].pose);
                pg.touchdown(Touchdown {
                    side: support.other(),
                    pose,
                })
                .unwrap();
                k += 1;
            }
        }
    }
}
