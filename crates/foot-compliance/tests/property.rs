//! Property tests: the heuristic's choice maximises the final support area
//! area(hull(contacts ∪ chosen extremes)) over the paper's candidate sets (one contact: the
//! four consecutive pairs; two contacts: the two sides of L), checked against brute force,
//! for random rectangular soles, contacts and sole poses (any yaw, tilted).

use foot_compliance::geometry::{hull_area, inside_margin};
use foot_compliance::heuristics::support_area;
use foot_compliance::{
    ContactCount, ContactObservation, ContactReducer, ExtremeSet, ReducedContacts,
    ReductionSettings, SoleGeometry, decide,
};
use nalgebra::{Isometry3, Point2, Point3, Translation3, UnitQuaternion, Vector3};
use proptest::prelude::*;

const TOL: f64 = 0.003;

fn pose_strategy() -> impl Strategy<Value = Isometry3<f64>> {
    (
        -2.0..2.0f64,
        -2.0..2.0f64,
        -0.5..0.5f64,
        -0.35..0.35f64,
        -0.35..0.35f64,
        -3.2..3.2f64,
    )
        .prop_map(|(x, y, z, r, p, yaw)| {
            Isometry3::from_parts(
                Translation3::new(x, y, z),
                UnitQuaternion::from_euler_angles(r, p, yaw),
            )
        })
}

fn reduce(pose: &Isometry3<f64>, pts: &[Point2<f64>]) -> ReducedContacts {
    let n = pose.rotation * Vector3::z();
    let obs: Vec<ContactObservation> = pts
        .iter()
        .map(|q| ContactObservation::new(pose * Point3::new(q.x, q.y, 0.0), 10.0 * n))
        .collect();
    let mut r = ContactReducer::new(ReductionSettings::default()).unwrap();
    let mut out = ReducedContacts::default();
    r.reduce(pose, &obs, &mut out).unwrap();
    out
}

/// Brute force over the one-contact candidates: the best hull area of a consecutive pair.
fn best_pair(sole: &SoleGeometry, c: Point2<f64>) -> f64 {
    (0..4)
        .map(|i| support_area(sole, &[c], ExtremeSet::of(&[i, (i + 1) % 4])))
        .fold(0.0, f64::max)
}

/// Brute force over the two sides of L, sides by the sign of the cross product.
fn sides(sole: &SoleGeometry, c1: Point2<f64>, c2: Point2<f64>) -> [ExtremeSet; 2] {
    let mut s = [ExtremeSet::EMPTY; 2];
    let v = c1 - c2;
    for (i, e) in sole.extremes().iter().enumerate() {
        let d = (v.x * (e - c2).y - v.y * (e - c2).x) / v.norm();
        if d > TOL {
            s[0].insert(i);
        } else if d < -TOL {
            s[1].insert(i);
        }
    }
    s
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 512, ..ProptestConfig::default() })]

    #[test]
    fn one_contact_maximises_support_area(
        length in 0.15..0.30f64, width in 0.08..0.16f64,
        u in -0.98..0.98f64, v in -0.98..0.98f64, pose in pose_strategy(),
    ) {
        let sole = SoleGeometry::rectangle(length, width).unwrap();
        let c = Point2::new(0.5 * length * u, 0.5 * width * v);
        let r = reduce(&pose, &[c]);
        prop_assert_eq!(r.count(), ContactCount::One);
        let d = decide(&sole, &r, TOL);
        prop_assert_eq!(d.extremes.len(), 2);
        let chosen = support_area(&sole, &[c], d.extremes);
        prop_assert!(chosen >= best_pair(&sole, c) - 1e-12);
        // Same answer at the identity pose: the choice does not depend on where the foot is.
        let d0 = decide(&sole, &reduce(&Isometry3::identity(), &[c]), TOL);
        prop_assert_eq!(d0.extremes, d.extremes);
    }

    #[test]
    fn two_contacts_maximise_support_area(
        length in 0.15..0.30f64, width in 0.08..0.16f64,
        u1 in -1.0..1.0f64, v1 in -1.0..1.0f64, u2 in -1.0..1.0f64, v2 in -1.0..1.0f64,
        pose in pose_strategy(),
    ) {
        let sole = SoleGeometry::rectangle(length, width).unwrap();
        let c1 = Point2::new(0.5 * length * u1, 0.5 * width * v1);
        let c2 = Point2::new(0.5 * length * u2, 0.5 * width * v2);
        prop_assume!((c1 - c2).norm() > 0.02);
        let r = reduce(&pose, &[c1, c2]);
        prop_assert_eq!(r.count(), ContactCount::Two);
        let d = decide(&sole, &r, TOL);
        let s = sides(&sole, c1, c2);
        prop_assert!(d.extremes == s[0] || d.extremes == s[1], "{:?} not a side {:?}", d.extremes, s);
        let chosen = support_area(&sole, &[c1, c2], d.extremes);
        let best = support_area(&sole, &[c1, c2], s[0]).max(support_area(&sole, &[c1, c2], s[1]));
        prop_assert!(chosen >= best - 1e-12, "chosen {} best {} {:?}", chosen, best, d.case);
        let d0 = decide(&sole, &reduce(&Isometry3::identity(), &[c1, c2]), TOL);
        prop_assert_eq!(d0.extremes, d.extremes);
    }

    #[test]
    fn reduction_is_the_convex_hull(
        pts in proptest::collection::vec((-0.12..0.12f64, -0.07..0.07f64), 1..60),
        pose in pose_strategy(),
    ) {
        let pts: Vec<Point2<f64>> = pts.into_iter().map(|(x, y)| Point2::new(x, y)).collect();
        let r = reduce(&pose, &pts);
        let (v, n) = r.sole_points();
        let v = &v[..n];
        // Every vertex is (within the merge tolerance) one of the inputs.
        for q in v {
            prop_assert!(pts.iter().any(|p| (p - q).norm() < 1e-9));
        }
        if (3..foot_compliance::MAX_SUPPORT).contains(&n) {
            // Every input is inside the hull (up to the merge tolerance), and the area is
            // the hull area of all the inputs when nothing had to be merged or thinned.
            for p in &pts {
                prop_assert!(inside_margin(v, *p) > -0.005 - 1e-9);
            }
            let merged = pts.iter().enumerate().any(|(i, a)| {
                pts.iter().skip(i + 1).any(|b| (a - b).norm() <= 0.005)
            });
            if !merged && pts.len() <= 16 {
                prop_assert!((hull_area(v) - hull_area(&pts)).abs() < 1e-12);
            }
        }
    }
}
