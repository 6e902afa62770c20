//! Plan sequences of whole landings on the kinematic bench: flat ground, a stone under the
//! heel, a step edge, and the fallbacks.

mod common;

use common::{Bench, KnownTerrain, Terrain, run};
use foot_compliance::{
    ComplianceError, ContactCase, ContactObservation, ExtremeSet, Fallback, FlatGround,
    FootLanding, Footprint, GroundModel, GroundSample, LandingEvent, LandingPhase, LandingSettings,
    PlanReason, SoleGeometry, SwingCommand, TouchdownEvent, flat_pose,
};
use nalgebra::{Point3, UnitQuaternion, Vector3};

const STEP: Footprint = Footprint {
    x: 0.25,
    y: 0.0,
    yaw: 0.0,
    lift_off_time: 0.0,
    touchdown_time: 0.8,
};

fn foot() -> FootLanding {
    foot_with(LandingSettings::default())
}

fn foot_with(settings: LandingSettings) -> FootLanding {
    FootLanding::new(
        "right_sole",
        SoleGeometry::hrp2(),
        settings,
        &flat_pose(0.0, 0.0, 0.0, 0.0),
    )
    .unwrap()
}

/// A foot on flat ground that has just lifted off for [`STEP`] (at t = 0, no contact).
fn lifted_off() -> (FootLanding, FlatGround) {
    let mut f = foot();
    f.schedule_step(STEP).unwrap();
    let g = FlatGround::new(0.0);
    f.update(0.0, &flat_pose(0.0, 0.0, 0.0, 0.0), &[], &g)
        .unwrap();
    (f, g)
}

/// Distinct consecutive reasons of a run.
fn compress(reasons: &[PlanReason]) -> Vec<PlanReason> {
    let mut out: Vec<PlanReason> = Vec::new();
    for &r in reasons {
        if out.last() != Some(&r) {
            out.push(r);
        }
    }
    out
}

struct Record {
    reasons: Vec<PlanReason>,
    touchdown: Option<TouchdownEvent>,
    aborted: Option<Fallback>,
    /// (time, extreme tasks active after the tick, tasks removed that tick, contacts added)
    changes: Vec<(f64, Vec<usize>, Vec<usize>, usize)>,
    max_z: f64,
    final_phase: LandingPhase,
    first_contact: (f64, f64),
}

fn land<G: GroundModel>(bench: &mut Bench, ground: &G, ticks: usize) -> (FootLanding, Record) {
    land_with(LandingSettings::default(), bench, ground, ticks)
}

fn land_with<G: GroundModel>(
    settings: LandingSettings,
    bench: &mut Bench,
    ground: &G,
    ticks: usize,
) -> (FootLanding, Record) {
    let mut f = foot_with(settings);
    f.schedule_step(STEP).unwrap();
    let mut rec = Record {
        reasons: Vec::new(),
        touchdown: None,
        aborted: None,
        changes: Vec::new(),
        max_z: f64::NEG_INFINITY,
        final_phase: LandingPhase::Stance,
        first_contact: (f64::NAN, f64::NAN),
    };
    run(&mut f, bench, ground, 0.0, ticks, |t, plan, b| {
        rec.reasons.push(plan.reason);
        rec.max_z = rec.max_z.max(b.pose.translation.vector.z);
        match plan.event {
            Some(LandingEvent::Touchdown(e)) => rec.touchdown = Some(e),
            Some(LandingEvent::Aborted { reason, .. }) => rec.aborted = Some(reason),
            None => {}
        }
        if plan.reason == PlanReason::FirstContact {
            let c = plan.contacts_added.as_slice()[0].sole_point;
            rec.first_contact = (c.x, c.y);
        }
        if !plan.extreme_tasks_removed.is_empty()
            || !plan.contacts_added.is_empty()
            || plan.reason == PlanReason::FirstContact
        {
            rec.changes.push((
                t,
                plan.extreme_tasks.iter().map(|e| e.extreme).collect(),
                plan.extreme_tasks_removed.as_slice().to_vec(),
                plan.contacts_added.len(),
            ));
        }
        rec.final_phase = plan.phase;
    });
    (f, rec)
}

#[test]
fn flat_ground_lands_at_once_on_four_corners() {
    let mut bench = Bench::new(Terrain::Flat(0.0), flat_pose(0.0, 0.0, 0.0, 0.0));
    let (f, rec) = land(&mut bench, &FlatGround::new(0.0), 1200);
    assert_eq!(
        compress(&rec.reasons),
        vec![
            PlanReason::LiftOff,
            PlanReason::SwingToMidpoint,
            PlanReason::SwingToTarget,
            PlanReason::SupportEstablished,
            PlanReason::Standing
        ]
    );
    let td = rec.touchdown.expect("touchdown");
    assert_eq!(td.case, ContactCase::Supported { contacts: 4 });
    assert_eq!(td.fallback, None);
    // Landed on the footprint, near the planned time, flat.
    let p = td.landed_pose.translation.vector;
    assert!(
        (p.x - STEP.x).abs() < 2e-3 && p.y.abs() < 1e-6 && p.z.abs() < 2e-4,
        "{p:?}"
    );
    assert!((td.time - STEP.touchdown_time).abs() < 0.02, "{}", td.time);
    // Phase 1 rose to the step height.
    assert!((rec.max_z - 0.05).abs() < 0.01, "apex {}", rec.max_z);
    // The support polygon is the sole itself, with the full ZMP margin (7 cm).
    assert_eq!(td.support_polygon.len(), 4);
    assert!((td.zmp_margin - 0.07).abs() < 1e-9);
    assert_eq!(f.plan().contacts.len(), 4);
    assert_eq!(rec.final_phase, LandingPhase::Stance);
}

#[test]
fn stone_under_the_heel_rotates_forward_onto_the_toes() {
    let mut bench = Bench::new(Terrain::Flat(0.0), flat_pose(0.0, 0.0, 0.0, 0.0));
    bench.stone = Some(Point3::new(STEP.x - 0.10, -0.02, 0.015));
    let (f, rec) = land(&mut bench, &FlatGround::new(0.0), 2500);
    let seq = compress(&rec.reasons);
    assert_eq!(
        seq[..6],
        [
            PlanReason::LiftOff,
            PlanReason::SwingToMidpoint,
            PlanReason::SwingToTarget,
            PlanReason::FirstContact,
            PlanReason::Complying,
            PlanReason::NewContact,
        ]
    );
    assert_eq!(
        seq[seq.len() - 2..],
        [PlanReason::SupportEstablished, PlanReason::Standing]
    );
    // First contact: one point, Eq. (17), the front edge (extremes 1, 2) is the largest.
    let ContactCase::OneContact { areas, edge } = rec.touchdown.unwrap().case else {
        panic!("case {:?}", rec.touchdown.unwrap().case)
    };
    assert_eq!(edge, 1);
    // The foot is still moving forward when it meets the stone: the contact is at y = -0.02
    // and some x behind the centre; triangle areas 0.5 * base * height by hand.
    let (cx, cy) = rec.first_contact;
    assert!((cy + 0.02).abs() < 1e-9 && cx < -0.05, "{cx} {cy}");
    let expect = [
        0.5 * 0.24 * (cy + 0.07),
        0.5 * 0.14 * (0.12 - cx),
        0.5 * 0.24 * (0.07 - cy),
        0.5 * 0.14 * (cx + 0.12),
    ];
    for (a, e) in areas.iter().zip(expect) {
        assert!((a - e).abs() < 1e-12, "{areas:?} {expect:?}");
    }
    // Sequence of task changes: first contact drives {1, 2}; the front-left corner (2),
    // farther along the rotation, touches first and its task goes; then support.
    assert_eq!(rec.changes[0].1, vec![1, 2]);
    assert_eq!(rec.changes[1].2, vec![2]);
    assert_eq!(rec.changes[1].1, vec![1]);
    assert_eq!(rec.changes[2].2, vec![1]);
    let td = rec.touchdown.unwrap();
    assert_eq!(td.fallback, None);
    // Support: the stone and the whole front edge, i.e. triangle (stone, e1, e2).
    let tri = foot_compliance::geometry::triangle_area(
        nalgebra::Point2::new(cx, cy),
        nalgebra::Point2::new(0.12, -0.07),
        nalgebra::Point2::new(0.12, 0.07),
    );
    let area = foot_compliance::geometry::polygon_area(td.support_polygon.as_slice());
    assert!((area - tri).abs() < 1e-9, "{area} {tri}");
    assert!(td.zmp_margin > 0.01, "margin {}", td.zmp_margin);
    // Landed on the stone and the toes: heel up by the stone's height.
    let toe = td.landed_pose * Point3::new(0.12, 0.0, 0.0);
    let heel = td.landed_pose * Point3::new(cx, cy, 0.0);
    assert!(
        toe.z.abs() < 5e-4 && (heel.z - 0.015).abs() < 5e-4,
        "{toe:?} {heel:?}"
    );
    assert!(td.first_contact_time < td.time);
    assert_eq!(f.plan().contacts.len(), td.support_polygon.len());
}

#[test]
fn step_edge_two_contacts_rotate_forward_down_the_step() {
    // The heel part lands on the upper level, the toe part overhangs a 3 cm step down; the
    // swing foot is pitched 2° toe-down (tracking error), so the first contact is the line of
    // the edge: two contacts, two extremes on each side (Fig. 2c); the toe side is larger.
    let terrain = Terrain::Step {
        x_edge: STEP.x - 0.03,
        near: 0.0,
        far: -0.03,
    };
    let mut bench = Bench::new(terrain, flat_pose(0.0, 0.0, 0.0, 0.0));
    bench.tilt = UnitQuaternion::from_euler_angles(0.0, 2f64.to_radians(), 0.0);
    let (_f, rec) = land(&mut bench, &KnownTerrain(terrain), 3000);
    let td = rec.touchdown.expect("touchdown");
    let ContactCase::TwoContactsTwoDown { areas } = td.case else {
        panic!("case {:?}", td.case)
    };
    // The 2° tilt lifts the edge line 1.4 mm above the sole origin, which the model puts
    // exactly on the upper level: contact comes 1.4 mm after the end of phase 2.
    assert!(
        matches!(td.fallback, Some(Fallback::NoContactAtTouchdown { predicted_z, .. }) if predicted_z == 0.0),
        "{:?}",
        td.fallback
    );
    // Sides: φ > 0 is the toe side here (L points from +y to −y end... either way the toe
    // quadrilateral is 0.14 × 0.16 and the heel one 0.14 × 0.08).
    let (big, small) = (areas[0].max(areas[1]), areas[0].min(areas[1]));
    assert!(
        (big - 0.14 * 0.16).abs() < 1e-9 && (small - 0.14 * 0.08).abs() < 1e-9,
        "{areas:?}"
    );
    assert_eq!(rec.changes[0].1, vec![1, 2]);
    // Toes on the lower level, the edge line on the upper one.
    let toe = td.landed_pose * Point3::new(0.12, 0.0, 0.0);
    let edge = td.landed_pose * Point3::new(-0.04, 0.0, 0.0);
    assert!(
        (toe.z + 0.03).abs() < 5e-4 && edge.z.abs() < 5e-4,
        "{toe:?} {edge:?}"
    );
    assert_eq!(
        compress(&rec.reasons),
        [
            PlanReason::LiftOff,
            PlanReason::SwingToMidpoint,
            PlanReason::SwingToTarget,
            PlanReason::SlowDescent,
            PlanReason::FirstContact,
            PlanReason::Complying,
            PlanReason::SupportEstablished,
            PlanReason::Standing,
        ]
    );
    // Both toe corners touch in the same tick: both tasks go at once.
    assert_eq!(rec.changes[1].2, vec![1, 2]);
    // Support: the edge line and the toe line, a 16 cm × 14 cm rectangle.
    let area = foot_compliance::geometry::polygon_area(td.support_polygon.as_slice());
    assert!((area - 0.16 * 0.14).abs() < 1e-9, "{area}");
    assert!((td.zmp_margin - 0.04).abs() < 1e-9);
}

#[test]
fn blind_on_a_step_edge_lowers_the_extremes_past_the_model() {
    // Same step edge, flat ground model: the toe targets (5 mm below the model) are reached
    // in the air, so they are lowered to the search limit, and the toes find the lower level.
    let terrain = Terrain::Step {
        x_edge: STEP.x - 0.03,
        near: 0.0,
        far: -0.03,
    };
    let mut bench = Bench::new(terrain, flat_pose(0.0, 0.0, 0.0, 0.0));
    bench.tilt = UnitQuaternion::from_euler_angles(0.0, 2f64.to_radians(), 0.0);
    let (_f, rec) = land(&mut bench, &FlatGround::new(0.0), 3000);
    let td = rec.touchdown.expect("touchdown");
    assert!(
        matches!(td.fallback, Some(Fallback::ExtremeBelowGroundModel { limit_z, .. }) if (limit_z + 0.04).abs() < 1e-12),
        "{:?}",
        td.fallback
    );
    let toe = td.landed_pose * Point3::new(0.12, 0.0, 0.0);
    assert!((toe.z + 0.03).abs() < 5e-4);
}

#[test]
fn no_contact_at_touchdown_descends_slowly_then_lands() {
    let mut bench = Bench::new(Terrain::Flat(-0.02), flat_pose(0.0, 0.0, 0.0, 0.0));
    // The foot starts on a 2 cm plate; the model believes the ground is flat at 0.
    let (_f, rec) = land(&mut bench, &FlatGround::new(0.0), 3000);
    assert!(compress(&rec.reasons).contains(&PlanReason::SlowDescent));
    let td = rec.touchdown.expect("touchdown");
    assert!(
        matches!(td.fallback, Some(Fallback::NoContactAtTouchdown { predicted_z, limit_z }) if predicted_z == 0.0 && (limit_z + 0.04).abs() < 1e-12)
    );
    assert!(td.time > STEP.touchdown_time);
    assert!((td.landed_pose.translation.vector.z + 0.02).abs() < 3e-4);
}

#[test]
fn a_faster_search_meets_a_lower_ground_sooner() {
    // The same 2 cm plate: the search below the model goes down at `search_speed` on
    // average, so five times the speed finds the ground in well under half the time, and
    // both land on the plate.
    let delay = |search_speed: f64| {
        let mut bench = Bench::new(Terrain::Flat(-0.02), flat_pose(0.0, 0.0, 0.0, 0.0));
        let settings = LandingSettings {
            search_speed,
            ..LandingSettings::default()
        };
        let (_f, rec) = land_with(settings, &mut bench, &FlatGround::new(0.0), 4000);
        let td = rec.touchdown.expect("touchdown");
        assert!((td.landed_pose.translation.vector.z + 0.02).abs() < 3e-4);
        td.time - STEP.touchdown_time
    };
    let (slow, fast) = (delay(0.02), delay(0.1));
    assert!(slow > 0.0 && fast > 0.0, "{slow} {fast}");
    assert!(fast < 0.5 * slow, "{fast} s against {slow} s");
}

#[test]
fn no_contact_within_the_limit_aborts_and_holds() {
    let mut bench = Bench::new(Terrain::Flat(-0.2), flat_pose(0.0, 0.0, 0.0, 0.0));
    let (f, rec) = land(&mut bench, &FlatGround::new(0.0), 6000);
    assert!(
        matches!(rec.aborted, Some(Fallback::NoContactWithinLimit { limit_z }) if (limit_z + 0.04).abs() < 1e-12)
    );
    assert_eq!(f.phase(), LandingPhase::Aborted);
    assert!(matches!(f.plan().swing, SwingCommand::Hold(_)));
    assert!(rec.touchdown.is_none());
    assert!(bench.pose.translation.vector.z > -0.041);
}

#[test]
fn contact_above_the_step_height_aborts() {
    let (mut f, g) = lifted_off();
    let pose = flat_pose(0.1, 0.0, 0.06, 0.0);
    // The rising sole has left the old support...
    f.update(0.1, &pose, &[], &g).unwrap();
    // ... and meets a contact above the step height.
    let c = ContactObservation::new(Point3::new(0.15, 0.0, 0.06), Vector3::new(0.0, 0.0, 5.0));
    let plan = f.update(0.3, &pose, &[c], &g).unwrap();
    assert_eq!(plan.phase, LandingPhase::Aborted);
    assert!(matches!(
        plan.event,
        Some(LandingEvent::Aborted { reason: Fallback::ContactAboveStepHeight { contact_z, limit_z }, .. })
            if contact_z == 0.06 && (limit_z - 0.05).abs() < 1e-12
    ));
    assert!(plan.contacts.is_empty());
    // A contact below the limit at the same moment would have been a first contact.
    let (mut f, _) = lifted_off();
    let pose = flat_pose(0.1, 0.0, 0.04, 0.0);
    f.update(0.1, &pose, &[], &g).unwrap();
    let c = ContactObservation::new(Point3::new(0.15, 0.0, 0.04), Vector3::new(0.0, 0.0, 5.0));
    assert_eq!(
        f.update(0.3, &pose, &[c], &g).unwrap().phase,
        LandingPhase::Complying
    );
}

/// A foot with the step scheduled, standing on flat ground on one stone `c` at its lift-off.
fn lifting_off_a_stone() -> (
    FootLanding,
    FlatGround,
    nalgebra::Isometry3<f64>,
    ContactObservation,
) {
    let mut f = foot();
    f.schedule_step(STEP).unwrap();
    let pose = flat_pose(0.0, 0.0, 0.0, 0.0);
    let c = ContactObservation::new(Point3::new(0.1, 0.0, 0.0), Vector3::new(0.0, 0.0, 5.0));
    (f, FlatGround::new(0.0), pose, c)
}

#[test]
fn lift_off_grace_ignores_the_old_support() {
    let (mut f, g, pose, c) = lifting_off_a_stone();
    f.update(0.0, &pose, &[c], &g).unwrap();
    assert_eq!(
        f.update(0.01, &pose, &[c], &g).unwrap().phase,
        LandingPhase::SwingToMidpoint
    );
    // After the grace, a stone still under the rising sole is the old support too, until
    // the sole has once been free of every contact (gravel: a foot that "landed" where it
    // lifted off, 20 ms after its lift-off; rough-walk's README, ninth session).
    assert_eq!(
        f.update(0.03, &pose, &[c], &g).unwrap().phase,
        LandingPhase::SwingToMidpoint
    );
    assert_eq!(
        f.update(0.04, &pose, &[], &g).unwrap().phase,
        LandingPhase::SwingToMidpoint
    );
    assert_eq!(
        f.update(0.05, &pose, &[c], &g).unwrap().phase,
        LandingPhase::Complying
    );
}

#[test]
fn a_sole_never_free_of_its_old_support_lands_once_it_descends() {
    // A sole dragged over its stone the whole rise: its contacts are ignored while it rises,
    // and the first one once it descends to the footprint (phase 2) is a first contact.
    let (mut f, g, pose, c) = lifting_off_a_stone();
    let plan = f.update(0.0, &pose, &[c], &g).unwrap();
    let rise_end = plan.swing_plan.expect("a swing plan").phase1.end_time;
    let mut t = 0.0;
    while t + 0.01 < rise_end {
        t += 0.01;
        assert_eq!(
            f.update(t, &pose, &[c], &g).unwrap().phase,
            LandingPhase::SwingToMidpoint,
            "at {t}"
        );
    }
    assert_eq!(
        f.update(rise_end, &pose, &[c], &g).unwrap().phase,
        LandingPhase::Complying
    );
}

#[test]
fn a_sole_that_bounces_off_its_first_contact_drives_every_extreme_down() {
    // Rough ground: the heel corner touched first and the sole bounced off it. Rotating about
    // the lost contact tipped the sole toe-down by 9 degrees in the air (rough-walk's
    // README, tenth session); every extreme now goes down instead.
    let (mut f, g) = lifted_off();
    let pose = flat_pose(STEP.x, STEP.y, 0.005, 0.0);
    let heel = pose * Point3::new(-0.12, 0.068, 0.0);
    let c = ContactObservation::new(heel, Vector3::new(0.0, 0.0, 50.0));
    let first = f.update(0.7, &pose, &[c], &g).unwrap();
    assert_eq!(first.reason, PlanReason::FirstContact);
    let chosen: Vec<usize> = first.extreme_tasks.iter().map(|e| e.extreme).collect();
    assert!(chosen.len() < 4, "{chosen:?}");
    let lost = f.update(0.701, &pose, &[], &g).unwrap();
    assert_eq!(lost.phase, LandingPhase::Complying);
    assert_eq!(lost.reason, PlanReason::ContactsLost);
    let all: Vec<usize> = lost.extreme_tasks.iter().map(|e| e.extreme).collect();
    assert_eq!(all, vec![0, 1, 2, 3]);
    // The new tasks aim at the ground model, below it by the press depth, like the others.
    let press = LandingSettings::default().press_depth;
    for e in lost.extreme_tasks.iter() {
        assert!((e.target_z + press).abs() < 1e-12, "{e:?}");
    }
}

#[test]
fn toe_stubbing_a_step_up_lowers_the_heel() {
    // The foot is still moving forward when its toe edge meets a 2 cm step up: the first
    // contacts are the toe edge, the line L through extremes 1 and 2 (Fig. 2 with L on the
    // sole's edge), so the heel corners 0 and 3 go down to the lower floor.
    let terrain = Terrain::Step {
        x_edge: STEP.x + 0.08,
        near: 0.0,
        far: 0.02,
    };
    let mut bench = Bench::new(terrain, flat_pose(0.0, 0.0, 0.0, 0.0));
    let (_f, rec) = land(&mut bench, &FlatGround::new(0.0), 3000);
    let td = rec.touchdown.expect("touchdown");
    let ContactCase::TwoContactsOnLine { areas, on_line } = td.case else {
        panic!("{:?}", td.case)
    };
    assert_eq!(on_line, ExtremeSet::of(&[1, 2]));
    assert!(areas[0].min(areas[1]) < 1e-12 && (areas[0].max(areas[1]) - 0.24 * 0.14).abs() < 1e-9);
    assert_eq!(rec.changes[0].1, vec![0, 3]);
    assert_eq!(td.fallback, None);
    assert!((td.zmp_margin - 0.07).abs() < 1e-9);
    let heel = td.landed_pose * Point3::new(-0.12, 0.0, 0.0);
    let toe = td.landed_pose * Point3::new(0.12, 0.0, 0.0);
    assert!(
        heel.z.abs() < 1e-4 && (toe.z - 0.02).abs() < 5e-4,
        "{heel:?} {toe:?}"
    );
}

/// The sole 25 cm ahead, resting flat on a 1 cm obstacle under its front 2 cm only.
fn front_on_obstacle() -> (nalgebra::Isometry3<f64>, Vec<ContactObservation>) {
    let pose = flat_pose(0.25, 0.0, 0.01, 0.0);
    let force = Vector3::new(0.0, 0.0, 20.0);
    let pts = [
        (0.10, -0.07),
        (0.12, -0.07),
        (0.12, 0.07),
        (0.10, 0.07),
        (0.11, 0.0),
    ];
    let obs = pts
        .iter()
        .map(|&(x, y)| ContactObservation::new(pose * Point3::new(x, y, 0.0), force))
        .collect();
    (pose, obs)
}

#[test]
fn a_polygon_too_small_for_the_zmp_margin_is_reported() {
    // Three or more contacts, all on the front 2 cm of the sole, and no pivot allowed (the
    // default): supported at once (no extreme task to widen it), but the ZMP reference (the
    // centre) is 10 cm outside.
    let (mut f, g) = lifted_off();
    let (pose, obs) = front_on_obstacle();
    let plan = f.update(0.7, &pose, &obs, &g).unwrap();
    let td = plan.touchdown().expect("touchdown");
    assert_eq!(td.case, ContactCase::Supported { contacts: 4 });
    let Some(Fallback::SupportTooSmall { margin, required }) = td.fallback else {
        panic!("{:?}", td.fallback)
    };
    assert!(
        (margin + 0.10).abs() < 1e-12 && required == 0.01,
        "{margin}"
    );
    assert_eq!(plan.contacts.len(), 4);
    assert!(plan.extreme_tasks.is_empty());
    assert_eq!(plan.phase, LandingPhase::Stance);
}

#[test]
fn a_thin_triangle_lands_at_once_instead_of_waiting_on_its_extreme_task() {
    // Fine gravel (rough-walk's README, ninth session): the heel lands first, then both heel
    // corners and a stone near the outer toe touch. The three contacts hold the sole still in
    // the stack, so the task left on the inner toe can drive nothing; the landing used to wait
    // on it for 0.2 s. The ZMP reference is 6 mm inside the triangle, short of the 1 cm margin:
    // supported at once, reported as too small.
    let (mut f, g) = lifted_off();
    let pose = flat_pose(0.25, 0.0, 0.0, 0.0);
    let force = Vector3::new(0.0, 0.0, 100.0);
    let observe = |pts: &[(f64, f64)]| -> Vec<ContactObservation> {
        pts.iter()
            .map(|&(x, y)| ContactObservation::new(pose * Point3::new(x, y, 0.0), force))
            .collect()
    };
    let plan = f
        .update(0.7, &pose, &observe(&[(-0.12, 0.065)]), &g)
        .unwrap();
    assert_eq!(plan.reason, PlanReason::FirstContact);
    assert!(!plan.extreme_tasks.is_empty());
    let triangle = [(-0.12, 0.065), (-0.12, -0.068), (0.102, -0.042)];
    let plan = f.update(0.705, &pose, &observe(&triangle), &g).unwrap();
    let td = plan
        .touchdown()
        .expect("touchdown on the first tick with three contacts");
    let Some(Fallback::SupportTooSmall { margin, .. }) = td.fallback else {
        panic!("{:?}", td.fallback)
    };
    assert!(margin > 0.0 && margin < 0.01, "{margin}");
    assert_eq!(td.support_polygon.len(), 3);
    assert!(plan.extreme_tasks.is_empty());
    assert!(!plan.extreme_tasks_removed.is_empty());
    assert_eq!(plan.phase, LandingPhase::Stance);
}

/// A landing that may pivot twice, lifted off flat ground.
fn lifted_off_with_pivots() -> (FootLanding, FlatGround) {
    let settings = LandingSettings {
        max_pivots: 2,
        ..LandingSettings::default()
    };
    let mut f = FootLanding::new(
        "right_sole",
        SoleGeometry::hrp2(),
        settings,
        &flat_pose(0.0, 0.0, 0.0, 0.0),
    )
    .unwrap();
    f.schedule_step(STEP).unwrap();
    let g = FlatGround::new(0.0);
    f.update(0.0, &flat_pose(0.0, 0.0, 0.0, 0.0), &[], &g)
        .unwrap();
    (f, g)
}

/// The sole of `front_on_obstacle`'s `pose` tilted about the obstacle's edge (sole x = 0.10)
/// until its heel touches the floor 1 cm lower.
fn heel_down_about_obstacle_edge(pose: &nalgebra::Isometry3<f64>) -> nalgebra::Isometry3<f64> {
    let pitch = -(0.01f64 / 0.22).asin();
    let edge_world = pose * Point3::new(0.10, 0.0, 0.0);
    nalgebra::Isometry3::from_parts(
        nalgebra::Translation3::from(edge_world.coords),
        UnitQuaternion::from_euler_angles(0.0, pitch, 0.0),
    ) * nalgebra::Translation3::new(-0.10, 0.0, 0.0)
}

/// The contacts of that tilted sole: the obstacle edge's two ends and the heel corners.
fn edge_and_heel(tilted: &nalgebra::Isometry3<f64>) -> Vec<ContactObservation> {
    let force = Vector3::new(0.0, 0.0, 20.0);
    [(0.10, -0.07), (0.10, 0.07), (-0.12, -0.07), (-0.12, 0.07)]
        .iter()
        .map(|&(x, y)| ContactObservation::new(tilted * Point3::new(x, y, 0.0), force))
        .collect()
}

#[test]
fn a_sole_on_an_obstacle_edge_tilts_about_it_until_the_heel_is_down() {
    // Fig. 8: the same front-only support, with pivots allowed. The ZMP reference lies
    // beyond the polygon's rear edge (x = 0.10): the sole tilts about it, the toe contacts
    // are released, the heel extremes 0 and 3 go down.
    let (mut f, g) = lifted_off_with_pivots();
    let (pose, obs) = front_on_obstacle();
    let plan = f.update(0.7, &pose, &obs, &g).unwrap().clone();
    assert_eq!(plan.phase, LandingPhase::Complying);
    assert_eq!(plan.reason, PlanReason::Pivoting);
    assert!(plan.touchdown().is_none());
    let mut tasks: Vec<usize> = plan.extreme_tasks.iter().map(|t| t.extreme).collect();
    tasks.sort();
    assert_eq!(tasks, vec![0, 3]);
    for t in plan.extreme_tasks.iter() {
        assert!(t.sole_point.x < 0.0 && t.target_z < t.current_z);
    }
    // Only the contacts on the pivot edge stay in the stack.
    assert_eq!(plan.contacts.len(), 2, "{:?}", plan.contacts);
    assert!(
        plan.contacts
            .iter()
            .all(|c| (c.sole_point.x - 0.10).abs() < 1e-9)
    );
    // Still pivoting while only the edge touches.
    let edge: Vec<ContactObservation> = obs
        .iter()
        .zip([true, false, false, true, false])
        .filter(|(_, on_edge)| *on_edge)
        .map(|(o, _)| *o)
        .collect();
    let plan = f.update(0.701, &pose, &edge, &g).unwrap();
    assert_eq!(plan.reason, PlanReason::Pivoting);
    assert_eq!(plan.extreme_tasks.len(), 2);
    // Tilted about the edge until the heel touches the floor 1 cm lower: supported on the
    // edge and the heel corners, the ZMP reference 7 cm inside.
    let tilted = heel_down_about_obstacle_edge(&pose);
    let landed = edge_and_heel(&tilted);
    assert!(
        (landed[2].point.z).abs() < 1e-9,
        "heel at {}",
        landed[2].point.z
    );
    let plan = f.update(0.8, &tilted, &landed, &g).unwrap();
    let td = plan.touchdown().expect("touchdown");
    assert!(
        !matches!(td.fallback, Some(Fallback::SupportTooSmall { .. })),
        "{:?}",
        td.fallback
    );
    assert!((td.zmp_margin - 0.07).abs() < 1e-9, "{}", td.zmp_margin);
    assert_eq!(td.support_polygon.len(), 4);
    assert!(plan.extreme_tasks.is_empty());
    assert_eq!(plan.phase, LandingPhase::Stance);
}

#[test]
fn three_contacts_along_the_pivot_edge_do_not_end_the_tilt() {
    // Rough terrain (rough-walk's README, eleventh session): a sole tilting about its edge
    // can touch at three or more points along that edge. They are the support it tilts
    // about, not a new one: the tilt goes on until something touches beyond the edge. The
    // landing used to check them as a support at once, spend its second pivot on the same
    // edge, and touch down on a sliver with the ZMP reference far outside.
    let (mut f, g) = lifted_off_with_pivots();
    let (pose, obs) = front_on_obstacle();
    let plan = f.update(0.7, &pose, &obs, &g).unwrap();
    assert_eq!(plan.reason, PlanReason::Pivoting);
    // Three points on the edge x = 0.10, the middle one 4 mm inside it: a thin triangle,
    // wider than the collinear tolerance (3 mm), that misses the sole centre by 10 cm.
    let force = Vector3::new(0.0, 0.0, 20.0);
    let on_edge: Vec<ContactObservation> = [(0.10, -0.07), (0.104, 0.0), (0.10, 0.07)]
        .iter()
        .map(|&(x, y)| ContactObservation::new(pose * Point3::new(x, y, 0.0), force))
        .collect();
    for k in 1..=20 {
        let plan = f
            .update(0.7 + 0.001 * k as f64, &pose, &on_edge, &g)
            .unwrap();
        assert_eq!(plan.phase, LandingPhase::Complying, "tick {k}");
        assert_eq!(plan.reason, PlanReason::Pivoting, "tick {k}");
        assert!(plan.touchdown().is_none(), "tick {k}: {:?}", plan.fallback);
        let mut tasks: Vec<usize> = plan.extreme_tasks.iter().map(|t| t.extreme).collect();
        tasks.sort();
        assert_eq!(tasks, vec![0, 3], "tick {k}");
    }
    // The heel comes down: supported on the edge and the heel, the centre well inside.
    let tilted = heel_down_about_obstacle_edge(&pose);
    let landed = edge_and_heel(&tilted);
    let plan = f.update(0.8, &tilted, &landed, &g).unwrap();
    let td = plan.touchdown().expect("touchdown");
    assert!(td.fallback.is_none(), "{:?}", td.fallback);
    assert!(td.zmp_margin > 0.05, "{}", td.zmp_margin);
}

#[test]
fn settle_ends_a_complying_landing_on_the_contacts_it_has() {
    let mut f = foot();
    f.schedule_step(STEP).unwrap();
    let g = FlatGround::new(0.0);
    let start = flat_pose(0.0, 0.0, 0.0, 0.0);
    f.update(0.0, &start, &[], &g).unwrap();
    // Not complying: nothing to settle.
    assert!(!f.settle(0.0, &start).unwrap());
    // One contact under the heel: complying with z-tasks on the toe extremes.
    let pose = flat_pose(0.25, 0.0, 0.01, 0.0);
    let c = ContactObservation::new(
        pose * Point3::new(-0.11, 0.0, 0.0),
        Vector3::new(0.0, 0.0, 30.0),
    );
    let plan = f.update(0.7, &pose, &[c], &g).unwrap();
    assert_eq!(plan.phase, LandingPhase::Complying);
    assert!(!plan.extreme_tasks.is_empty());
    f.update(0.75, &pose, &[c], &g).unwrap();
    assert!(f.settle(0.75, &pose).unwrap());
    let plan = f.plan();
    assert_eq!(plan.phase, LandingPhase::Stance);
    assert!(plan.extreme_tasks.is_empty());
    assert!(!plan.extreme_tasks_removed.is_empty());
    let td = plan.touchdown().expect("touchdown");
    let Some(Fallback::Settled {
        complying_for,
        contacts,
    }) = td.fallback
    else {
        panic!("{:?}", td.fallback)
    };
    assert!((complying_for - 0.05).abs() < 1e-12 && contacts == 1);
    assert_eq!(td.support_polygon.len(), 1);
    assert_eq!(f.phase(), LandingPhase::Stance);
    // Settled once: a second call does nothing.
    assert!(!f.settle(0.76, &pose).unwrap());
}

struct Unsure;
impl GroundModel for Unsure {
    fn sample(&self, _x: f64, _y: f64) -> Option<GroundSample> {
        Some(GroundSample {
            height: 0.3,
            normal: Vector3::z(),
            confidence: 0.1,
        })
    }
}

#[test]
fn unsure_ground_model_falls_back_to_flat_ground() {
    let mut f = foot();
    f.schedule_step(STEP).unwrap();
    let plan = f
        .update(0.0, &flat_pose(0.0, 0.0, 0.01, 0.0), &[], &Unsure)
        .unwrap();
    let sp = plan.swing_plan.unwrap();
    assert_eq!(sp.target_height, 0.01);
    assert!(
        matches!(plan.fallback, Some(Fallback::GroundNotTrusted { confidence }) if (confidence - 0.1).abs() < 1e-12)
    );
}

#[test]
fn swing_phases_follow_the_footprint_and_its_updates() {
    let mut f = foot();
    let g = FlatGround::new(0.02);
    let start = flat_pose(0.0, 0.0, 0.0, 0.0);
    f.schedule_step(Footprint { yaw: 0.4, ..STEP }).unwrap();
    let plan = f.update(0.0, &start, &[], &g).unwrap();
    let SwingCommand::Track(p1) = plan.swing else {
        panic!()
    };
    let v = p1.end_pose.translation.vector;
    assert!((v.x - 0.125).abs() < 1e-12 && v.y == 0.0 && (v.z - 0.07).abs() < 1e-12);
    assert!((p1.end_time - 0.4).abs() < 1e-12);
    assert!((p1.end_pose.rotation.euler_angles().2 - 0.2).abs() < 1e-12);
    assert!((p1.end_linear_velocity.x - 0.25 / 0.8).abs() < 1e-12);
    let plan = f.update(0.5, &start, &[], &g).unwrap();
    let SwingCommand::Track(p2) = plan.swing else {
        panic!()
    };
    let v = p2.end_pose.translation.vector;
    assert!((v.x - 0.25).abs() < 1e-12 && (v.z - 0.02).abs() < 1e-12);
    assert!((p2.end_linear_velocity.z + 0.02).abs() < 1e-12 && p2.end_time == 0.8);
    // walk-mpc moves the footprint: phase 2 follows at the next tick.
    f.schedule_step(Footprint {
        x: 0.3,
        y: 0.05,
        ..STEP
    })
    .unwrap();
    let plan = f.update(0.501, &start, &[], &g).unwrap();
    let SwingCommand::Track(p2) = plan.swing else {
        panic!()
    };
    assert!((p2.end_pose.translation.vector.x - 0.3).abs() < 1e-12);
    assert!((p2.end_pose.translation.vector.y - 0.05).abs() < 1e-12);
}

/// With an approach height, phase 2 stops its descent that far above the target, at the
/// touchdown speed, and the sole covers the rest straight down at that speed; the slow search
/// below the target starts only at the planned touchdown time.
#[test]
fn an_approach_covers_the_last_millimetres_at_the_touchdown_speed() {
    let mut settings = LandingSettings::default();
    settings.swing.touchdown_speed = 0.05;
    settings.swing.approach_height = 0.008;
    let mut f = foot_with(settings);
    let g = FlatGround::new(0.02);
    let start = flat_pose(0.0, 0.0, 0.0, 0.0);
    f.schedule_step(STEP).unwrap();
    f.update(0.0, &start, &[], &g).unwrap();
    // Phase 2 (0.4-0.64 s) ends 8 mm above the target, 0.16 s before touchdown, at 5 cm/s.
    let plan = f.update(0.5, &start, &[], &g).unwrap();
    let SwingCommand::Track(p2) = plan.swing else {
        panic!("{:?}", plan.swing)
    };
    let v = p2.end_pose.translation.vector;
    assert!(
        (v.x - 0.25).abs() < 1e-12 && (v.z - 0.028).abs() < 1e-12,
        "{v:?}"
    );
    assert!((p2.end_time - 0.64).abs() < 1e-12, "{}", p2.end_time);
    assert!((p2.end_linear_velocity.z + 0.05).abs() < 1e-12);
    // The approach: from there to the target, at the same speed (constant: Eq. A.4's initial
    // acceleration is zero for it).
    let plan = f.update(0.7, &start, &[], &g).unwrap();
    assert_eq!(plan.phase, LandingPhase::SwingToTarget);
    let SwingCommand::Track(a) = plan.swing else {
        panic!("{:?}", plan.swing)
    };
    assert!((a.end_pose.translation.vector.z - 0.02).abs() < 1e-12);
    assert!(a.end_time == 0.8 && (a.end_linear_velocity.z + 0.05).abs() < 1e-12);
    let dz = a.end_pose.translation.vector.z - p2.end_pose.translation.vector.z;
    let acc = initial_acceleration(dz, -0.05, -0.05, a.end_time - p2.end_time);
    assert!(acc.abs() < 1e-9, "{acc}");
    // No contact by the planned touchdown: the search below the target begins.
    let plan = f.update(0.801, &start, &[], &g).unwrap();
    assert_eq!(plan.phase, LandingPhase::SlowDescent);
    // A long approach is capped at half of phase 2.
    let mut settings = LandingSettings::default();
    settings.swing.approach_height = 1.0;
    let mut f = foot_with(settings);
    f.schedule_step(STEP).unwrap();
    f.update(0.0, &start, &[], &g).unwrap();
    let plan = f.update(0.5, &start, &[], &g).unwrap();
    let SwingCommand::Track(p2) = plan.swing else {
        panic!("{:?}", plan.swing)
    };
    assert!((p2.end_time - 0.6).abs() < 1e-12, "{}", p2.end_time);
    // A negative approach height is refused.
    let mut bad = LandingSettings::default();
    bad.swing.approach_height = -0.01;
    assert!(matches!(
        FootLanding::new("s", SoleGeometry::hrp2(), bad, &start),
        Err(ComplianceError::InvalidSetting {
            name: "approach_height",
            ..
        })
    ));
}

/// Eq. (A.4)'s initial acceleration (sot-hqp's `interpolation_acceleration`, which this crate
/// does not depend on).
fn initial_acceleration(dx: f64, v0: f64, vf: f64, t: f64) -> f64 {
    6.0 / (t * t) * dx - 2.0 / t * (vf + 2.0 * v0)
}

#[test]
fn stance_contacts_and_names() {
    let f = foot();
    let plan = f.plan();
    assert_eq!(plan.contacts_added.len(), 4);
    let names: Vec<&str> = plan
        .contacts
        .iter()
        .map(|c| plan.contact_name(c.id))
        .collect();
    assert_eq!(
        names,
        [
            "right_sole/c0",
            "right_sole/c1",
            "right_sole/c2",
            "right_sole/c3"
        ]
    );
    assert_eq!(plan.extreme_task_name(3), "right_sole/e3");
}

#[test]
fn bad_inputs_are_typed_errors() {
    let sole = SoleGeometry::hrp2();
    let pose = flat_pose(0.0, 0.0, 0.0, 0.0);
    assert_eq!(
        FootLanding::new("", sole, LandingSettings::default(), &pose).unwrap_err(),
        ComplianceError::EmptyName
    );
    let bad = LandingSettings {
        max_descent_speed: -1.0,
        ..LandingSettings::default()
    };
    assert!(matches!(
        FootLanding::new("f", sole, bad, &pose),
        Err(ComplianceError::InvalidSetting {
            name: "max_descent_speed",
            ..
        })
    ));
    let bad = LandingSettings {
        search_speed: 0.0,
        ..LandingSettings::default()
    };
    assert!(matches!(
        FootLanding::new("f", sole, bad, &pose),
        Err(ComplianceError::InvalidSetting {
            name: "search_speed",
            ..
        })
    ));
    let mut f = foot();
    assert!(matches!(
        f.schedule_step(Footprint {
            touchdown_time: -1.0,
            ..STEP
        }),
        Err(ComplianceError::InvalidFootprint { .. })
    ));
    assert!(matches!(
        f.schedule_step(Footprint {
            x: f64::NAN,
            ..STEP
        }),
        Err(ComplianceError::NonFinite { .. })
    ));
    let g = FlatGround::new(0.0);
    assert!(matches!(
        f.update(f64::INFINITY, &pose, &[], &g),
        Err(ComplianceError::NonFinite { what: "time" })
    ));
    let nan_pose = flat_pose(f64::NAN, 0.0, 0.0, 0.0);
    assert!(matches!(
        f.update(0.0, &nan_pose, &[], &g),
        Err(ComplianceError::NonFinite { what: "sole pose" })
    ));
    f.schedule_step(STEP).unwrap();
    f.update(0.0, &pose, &[], &g).unwrap();
    let c = ContactObservation::new(Point3::new(f64::NAN, 0.0, 0.0), Vector3::z());
    assert!(matches!(
        f.update(0.1, &pose, &[c], &g),
        Err(ComplianceError::NonFinite {
            what: "contact observation"
        })
    ));
}

#[test]
fn yawed_step_onto_a_stone_takes_the_same_case() {
    // The whole stone landing turned by 0.8 rad about the world z axis (and the foot yawing
    // from 0 to 0.8 during the swing): the heuristic sees the same sole-frame contact.
    let yaw = 0.8f64;
    let (s, c) = yaw.sin_cos();
    let step = Footprint {
        x: 0.25 * c,
        y: 0.25 * s,
        yaw,
        ..STEP
    };
    let mut bench = Bench::new(Terrain::Flat(0.0), flat_pose(0.0, 0.0, 0.0, 0.0));
    // Under the heel of the landed foot: sole point (-0.10, -0.02) at the footprint.
    let local = (-0.10, -0.02);
    bench.stone = Some(Point3::new(
        step.x + c * local.0 - s * local.1,
        step.y + s * local.0 + c * local.1,
        0.015,
    ));
    let mut f = foot();
    f.schedule_step(step).unwrap();
    let mut first: Option<(ContactCase, Vec<usize>)> = None;
    let mut td = None;
    run(
        &mut f,
        &mut bench,
        &FlatGround::new(0.0),
        0.0,
        2500,
        |_, plan, _| {
            if plan.reason == PlanReason::FirstContact {
                first = Some((
                    plan.case,
                    plan.extreme_tasks.iter().map(|t| t.extreme).collect(),
                ));
            }
            if let Some(e) = plan.touchdown() {
                td = Some(*e);
            }
        },
    );
    let (case, driven) = first.expect("first contact");
    assert!(
        matches!(case, ContactCase::OneContact { edge: 1, .. }),
        "{case:?}"
    );
    assert_eq!(driven, vec![1, 2]);
    let td = td.expect("touchdown");
    assert_eq!(td.fallback, None);
    // Landed facing the footprint's yaw (the rotation tilts it about the stone only).
    let x_axis = td.landed_pose.rotation * Vector3::x();
    assert!((x_axis.y.atan2(x_axis.x) - yaw).abs() < 0.01);
}

#[test]
fn swing_yaw_takes_the_short_way_round() {
    let mut f = FootLanding::new(
        "l",
        SoleGeometry::hrp2(),
        LandingSettings::default(),
        &flat_pose(0.0, 0.0, 0.0, 3.0),
    )
    .unwrap();
    f.schedule_step(Footprint { yaw: -3.0, ..STEP }).unwrap();
    let plan = f
        .update(
            0.0,
            &flat_pose(0.0, 0.0, 0.0, 3.0),
            &[],
            &FlatGround::new(0.0),
        )
        .unwrap();
    let SwingCommand::Track(p1) = plan.swing else {
        panic!()
    };
    // From 3.0 to −3.0 the short way is +0.283 rad through π: the mid-point is at 3.1416.
    let x = p1.end_pose.rotation * Vector3::x();
    let mid = x.y.atan2(x.x);
    let expect = 3.0 + 0.5 * (2.0 * std::f64::consts::PI - 6.0);
    assert!(
        (foot_compliance::swing::wrap_angle(mid - expect)).abs() < 1e-9,
        "{mid}"
    );
    assert!((p1.end_angular_velocity.z - (2.0 * std::f64::consts::PI - 6.0) / 0.8).abs() < 1e-9);
}

#[test]
fn a_next_step_scheduled_before_touchdown_is_kept() {
    let mut bench = Bench::new(Terrain::Flat(0.0), flat_pose(0.0, 0.0, 0.0, 0.0));
    let mut f = foot();
    f.schedule_step(STEP).unwrap();
    let next = Footprint {
        x: 0.5,
        lift_off_time: 1.6,
        touchdown_time: 2.4,
        ..STEP
    };
    let mut lift_offs = Vec::new();
    let mut touchdowns = 0;
    run(
        &mut f,
        &mut bench,
        &FlatGround::new(0.0),
        0.0,
        2600,
        |t, plan, _| {
            if plan.reason == PlanReason::LiftOff {
                lift_offs.push(t);
            }
            if plan.touchdown().is_some() {
                touchdowns += 1;
            }
        },
    );
    // Without the next footprint: one step only.
    assert_eq!((lift_offs.len(), touchdowns), (1, 1));

    let mut bench = Bench::new(Terrain::Flat(0.0), flat_pose(0.0, 0.0, 0.0, 0.0));
    let mut f = foot();
    f.schedule_step(STEP).unwrap();
    let mut lift_offs = Vec::new();
    let mut touchdowns = 0;
    let g = FlatGround::new(0.0);
    for k in 0..2600 {
        let t = k as f64 * common::DT;
        if k == 500 {
            // walk-mpc sends the step after, mid-swing.
            f.schedule_step(next).unwrap();
        }
        let pose = bench.pose;
        bench.sense();
        let plan = f.update(t, &pose, &bench.observed, &g).unwrap();
        if plan.reason == PlanReason::LiftOff {
            lift_offs.push(t);
        }
        if plan.touchdown().is_some() {
            touchdowns += 1;
        }
        bench.step(plan, t);
    }
    assert_eq!(touchdowns, 2);
    assert_eq!(lift_offs.len(), 2);
    assert!((lift_offs[1] - 1.6).abs() < 1e-9);
    assert!((bench.pose.translation.vector.x - 0.5).abs() < 3e-3);
}

/// walk-mpc, waiting for an external touchdown, assumes a late foot lands one sampling period
/// later and moves the footprint's time on at every iteration: the foot must still descend.
#[test]
fn a_late_foot_descends_while_its_footprint_time_moves_on() {
    // The ground is 1 cm below the foot's lift-off height (the flat assumption).
    let mut bench = Bench::new(Terrain::Flat(-0.01), flat_pose(0.0, 0.0, 0.0, 0.0));
    let mut f = foot();
    f.schedule_step(STEP).unwrap();
    let mut touchdown = None;
    let mut fp = STEP;
    for k in 0..3000 {
        let time = k as f64 * common::DT;
        // The pattern generator's iteration: from the planned touchdown on, every 0.1 s.
        if time >= fp.touchdown_time - 1e-3 - 1e-9 && touchdown.is_none() {
            fp.touchdown_time += 0.1;
            f.schedule_step(fp).unwrap();
        }
        let pose = bench.pose;
        bench.sense();
        let plan = f
            .update(time, &pose, &bench.observed, &FlatGround::new(0.0))
            .unwrap();
        if let Some(LandingEvent::Touchdown(e)) = plan.event {
            touchdown = Some(e);
        }
        bench.step(f.plan(), time);
    }
    let td = touchdown.expect("the late foot never landed");
    // 1 cm below at the touchdown speed (2 cm/s), plus the contact's settling.
    assert!(
        td.time < STEP.touchdown_time + 0.01 / 0.02 + 0.2,
        "landed at {:.3} s",
        td.time
    );
    assert!((td.landed_pose.translation.vector.z + 0.01).abs() < 3e-4);
}
