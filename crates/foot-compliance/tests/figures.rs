//! Every case of Fig. 1 and Fig. 2 with the expected result written out by hand, on the
//! HRP-2 sole (24 cm × 14 cm; extremes 0 rear-right, 1 front-right, 2 front-left,
//! 3 rear-left), then the same under rotated and tilted sole poses, and collinear and
//! duplicate contacts.

use foot_compliance::heuristics::rotate_to_line;
use foot_compliance::{
    ContactCase, ContactCount, ContactObservation, ContactReducer, ExtremeSet, ReducedContacts,
    ReductionSettings, SoleGeometry, decide, one_contact, two_contacts,
};
use nalgebra::{Isometry3, Point2, Point3, Translation3, UnitQuaternion, Vector3};

const TOL: f64 = 0.003;

fn sole() -> SoleGeometry {
    SoleGeometry::hrp2()
}

fn p(x: f64, y: f64) -> Point2<f64> {
    Point2::new(x, y)
}

/// Observations at sole-frame points for a sole pose (force along the sole normal).
fn observe(pose: &Isometry3<f64>, pts: &[(f64, f64)]) -> Vec<ContactObservation> {
    let n = pose.rotation * Vector3::z();
    pts.iter()
        .map(|&(x, y)| ContactObservation::new(pose * Point3::new(x, y, 0.0), 15.0 * n))
        .collect()
}

fn reduce(pose: &Isometry3<f64>, pts: &[(f64, f64)]) -> ReducedContacts {
    let mut r = ContactReducer::new(ReductionSettings::default()).unwrap();
    let mut out = ReducedContacts::default();
    r.reduce(pose, &observe(pose, pts), &mut out).unwrap();
    out
}

fn vertex_set(r: &ReducedContacts) -> Vec<(i64, i64)> {
    // In millimetres, sorted, to compare with hand-written vertex lists.
    let mut v: Vec<(i64, i64)> = r
        .vertices
        .iter()
        .map(|c| {
            (
                (c.sole.x * 1000.0).round() as i64,
                (c.sole.y * 1000.0).round() as i64,
            )
        })
        .collect();
    v.sort();
    v
}

fn mm(v: &[(i64, i64)]) -> Vec<(i64, i64)> {
    let mut v = v.to_vec();
    v.sort();
    v
}

fn poses() -> Vec<Isometry3<f64>> {
    vec![
        Isometry3::identity(),
        Isometry3::from_parts(
            Translation3::new(1.3, -0.4, 0.05),
            UnitQuaternion::from_euler_angles(0.0, 0.0, 1.9),
        ),
        // Tilted sole: 12° roll, −8° pitch, any yaw.
        Isometry3::from_parts(
            Translation3::new(-0.7, 2.0, 0.3),
            UnitQuaternion::from_euler_angles(0.21, -0.14, -2.7),
        ),
    ]
}

// ---------------- Fig. 1: contact surfaces with 5, 4, 3 and 2 hull points ----------------

#[test]
fn fig1_five_points() {
    // A pentagonal patch plus interior points: the interior ones are not contacts.
    let pts = [
        (0.00, 0.05),
        (0.05, 0.02),
        (0.03, -0.04),
        (-0.03, -0.04),
        (-0.05, 0.02),
        (0.0, 0.0),
        (0.01, -0.01),
        (-0.02, 0.01),
    ];
    for pose in poses() {
        let r = reduce(&pose, &pts);
        assert_eq!(r.count(), ContactCount::ThreeOrMore);
        assert_eq!(
            vertex_set(&r),
            mm(&[(0, 50), (50, 20), (30, -40), (-30, -40), (-50, 20)])
        );
        assert_eq!(
            decide(&sole(), &r, TOL).case,
            ContactCase::Supported { contacts: 5 }
        );
    }
}

#[test]
fn fig1_four_points() {
    // A rectangle patch under the toe with points on its edges and inside.
    let pts = [
        (0.06, -0.05),
        (0.12, -0.05),
        (0.12, 0.05),
        (0.06, 0.05),
        (0.09, -0.05),
        (0.12, 0.0),
        (0.09, 0.0),
    ];
    for pose in poses() {
        let r = reduce(&pose, &pts);
        assert_eq!(
            vertex_set(&r),
            mm(&[(60, -50), (120, -50), (120, 50), (60, 50)])
        );
        assert_eq!(decide(&sole(), &r, TOL).extremes, ExtremeSet::EMPTY);
    }
}

#[test]
fn fig1_three_points() {
    // A triangle with points on its edges (collinear with them) and inside.
    let pts = [
        (-0.10, -0.06),
        (0.10, 0.0),
        (-0.10, 0.06),
        (-0.10, 0.0),
        (0.0, 0.03),
        (-0.05, 0.0),
    ];
    for pose in poses() {
        let r = reduce(&pose, &pts);
        assert_eq!(vertex_set(&r), mm(&[(-100, -60), (100, 0), (-100, 60)]));
        assert_eq!(r.count(), ContactCount::ThreeOrMore);
    }
}

#[test]
fn fig1_two_points() {
    // A line contact (the sole resting on an edge): its two ends.
    let pts = [
        (-0.08, -0.07),
        (-0.04, -0.03),
        (0.0, 0.01),
        (0.04, 0.05),
        (0.01, 0.02),
    ];
    for pose in poses() {
        let r = reduce(&pose, &pts);
        assert_eq!(r.count(), ContactCount::Two);
        assert_eq!(vertex_set(&r), mm(&[(-80, -70), (40, 50)]));
    }
}

// ---------------- Fig. 2a: one contact, Eq. (17) ----------------

/// Expected triangle areas 0.5 × base × height for the HRP-2 sole and contact (x, y):
/// edges 0 (right, y = −0.07), 1 (front, x = 0.12), 2 (left, y = 0.07), 3 (rear, x = −0.12).
fn areas_by_hand(x: f64, y: f64) -> [f64; 4] {
    [
        0.5 * 0.24 * (y + 0.07),
        0.5 * 0.14 * (0.12 - x),
        0.5 * 0.24 * (0.07 - y),
        0.5 * 0.14 * (x + 0.12),
    ]
}

#[test]
fn fig2a_one_contact_cases() {
    // (contact, expected edge, expected extremes)
    let cases = [
        ((-0.10, -0.05), 1, [1, 2]), // near the rear-right corner: the toes go down
        ((-0.11, 0.0), 1, [1, 2]),   // heel centre (stone under the heel): toes
        ((0.11, 0.0), 3, [3, 0]),    // toe centre: the heel
        ((0.0, -0.06), 2, [2, 3]),   // right side: the left side goes down
        ((0.02, 0.065), 0, [0, 1]),  // left side: the right side goes down
        ((0.10, 0.06), 0, [0, 1]),   // near the front-left corner: A0 = 0.0156 beats A3 = 0.0154
    ];
    for ((x, y), edge, ext) in cases {
        let expect = areas_by_hand(x, y);
        let best = (0..4).fold(0, |b, i| if expect[i] > expect[b] { i } else { b });
        assert_eq!(
            best, edge,
            "hand-derived case table is wrong for ({x}, {y})"
        );
        for pose in poses() {
            let r = reduce(&pose, &[(x, y)]);
            assert_eq!(r.count(), ContactCount::One);
            let d = decide(&sole(), &r, TOL);
            let ContactCase::OneContact { areas, edge: e } = d.case else {
                panic!("{:?}", d.case)
            };
            assert_eq!(e, edge, "({x}, {y})");
            for (a, b) in areas.iter().zip(expect) {
                assert!((a - b).abs() < 1e-12, "{areas:?} vs {expect:?}");
            }
            assert_eq!(d.extremes, ExtremeSet::of(&ext), "({x}, {y})");
        }
    }
}

// ---------------- Fig. 2b: two contacts, one extreme alone ----------------

#[test]
fn fig2b_one_extreme_alone_three_go_down() {
    let cases = [
        // L cuts off the front-right corner (1): 0, 2, 3 go down.
        ((0.06, -0.07), (0.12, -0.01), 1, [0, 2, 3]),
        // L cuts off the rear-left corner (3): 0, 1, 2 go down.
        ((-0.12, 0.03), (-0.08, 0.07), 3, [0, 1, 2]),
        // A long diagonal chord from the rear edge near corner 0 to the left edge near the
        // front: L passes above corner 2 (at x = 0.12 it is at y = 0.082), so the rear-left
        // corner 3 is alone above it and 0, 1, 2 go down.
        ((-0.12, -0.06), (0.10, 0.07), 3, [0, 1, 2]),
    ];
    for (c1, c2, lone, down) in cases {
        for pose in poses() {
            let r = reduce(&pose, &[c1, c2]);
            assert_eq!(r.count(), ContactCount::Two);
            let d = decide(&sole(), &r, TOL);
            assert_eq!(
                d.case,
                ContactCase::TwoContactsThreeDown { lone },
                "{c1:?} {c2:?}"
            );
            assert_eq!(d.extremes, ExtremeSet::of(&down));
        }
    }
}

// ---------------- Fig. 2c: two contacts, two and two ----------------

#[test]
fn fig2c_two_and_two_the_larger_quadrilateral_goes_down() {
    // (c1, c2, expected extremes, expected quadrilateral areas (down side, other side))
    let cases = [
        // Transverse line behind the centre: toe trapezoid 0.14 × 0.175, heel 0.14 × 0.065.
        (
            (-0.06, -0.07),
            (-0.05, 0.07),
            [1, 2],
            (0.14 * 0.175, 0.14 * 0.065),
        ),
        // Transverse line in front of the centre: the heel goes down.
        (
            (0.08, -0.07),
            (0.06, 0.07),
            [0, 3],
            (0.14 * 0.19, 0.14 * 0.05),
        ),
        // Longitudinal line on the left half: the right side goes down.
        (
            (-0.12, 0.03),
            (0.12, 0.02),
            [0, 1],
            (0.24 * 0.095, 0.24 * 0.045),
        ),
    ];
    for (c1, c2, down, (big, small)) in cases {
        for pose in poses() {
            let r = reduce(&pose, &[c1, c2]);
            let d = decide(&sole(), &r, TOL);
            let ContactCase::TwoContactsTwoDown { areas } = d.case else {
                panic!("{:?}", d.case)
            };
            let (hi, lo) = (areas[0].max(areas[1]), areas[0].min(areas[1]));
            assert!(
                (hi - big).abs() < 1e-12 && (lo - small).abs() < 1e-12,
                "{areas:?}"
            );
            assert_eq!(d.extremes, ExtremeSet::of(&down), "{c1:?} {c2:?}");
        }
    }
}

#[test]
fn two_contacts_on_a_sole_edge_drive_the_other_edge() {
    // L is the heel edge: extremes 0 and 3 are on it, 1 and 2 go down (the whole sole).
    let d = two_contacts(sole().extremes(), p(-0.12, -0.05), p(-0.12, 0.05), TOL);
    let ContactCase::TwoContactsOnLine { areas, on_line } = d.case else {
        panic!("{:?}", d.case)
    };
    assert_eq!(on_line, ExtremeSet::of(&[0, 3]));
    assert!((areas[0].max(areas[1]) - 0.5 * (0.14 + 0.10) * 0.24).abs() < 1e-12);
    assert_eq!(d.extremes, ExtremeSet::of(&[1, 2]));
    // L along a diagonal through extremes 0 and 2: 1 and 3 each alone on a side; the two
    // triangles are equal, the tie goes to the φ > 0 side, which is extreme 3's.
    let d = two_contacts(sole().extremes(), p(-0.06, -0.035), p(0.06, 0.035), TOL);
    assert!(matches!(d.case, ContactCase::TwoContactsOnLine { .. }));
    assert_eq!(d.extremes.len(), 1);
}

#[test]
fn eq18_19_side_sign_matches_the_cross_product() {
    // Eq. (18)-(19): the rotated y component is the signed distance to L, its sign the
    // side; it must equal cross(v, v_i)/|v| with v = c1 − c2, v_i = e − c2.
    let c1 = p(0.03, -0.02);
    let c2 = p(-0.05, 0.04);
    for e in sole().extremes() {
        let (vfx, vfy) = rotate_to_line(c1, c2, *e);
        let v = c1 - c2;
        let vi = e - c2;
        let cross = (v.x * vi.y - v.y * vi.x) / v.norm();
        let dot = v.dot(&vi) / v.norm();
        assert!((vfy - cross).abs() < 1e-15 && (vfx - dot).abs() < 1e-15);
        let phi = vfy.atan2(vfx);
        assert_eq!(phi > 0.0, cross > 0.0);
    }
}

#[test]
fn one_contact_function_on_a_rotated_sole_polygon() {
    // The heuristic only sees sole-frame points: a non-rectangular convex sole works too.
    let sole =
        SoleGeometry::from_extremes([p(-0.1, -0.05), p(0.12, -0.07), p(0.12, 0.07), p(-0.1, 0.05)])
            .unwrap();
    let d = one_contact(sole.extremes(), p(-0.09, 0.0));
    assert_eq!(d.extremes, ExtremeSet::of(&[1, 2]));
}

// ---------------- collinear and duplicate contacts ----------------

#[test]
fn collinear_contacts_count_as_two() {
    for pose in poses() {
        // Exactly collinear, along the toe edge.
        let r = reduce(
            &pose,
            &[(0.12, -0.07), (0.12, -0.02), (0.12, 0.03), (0.12, 0.07)],
        );
        assert_eq!(r.count(), ContactCount::Two);
        assert_eq!(vertex_set(&r), mm(&[(120, -70), (120, 70)]));
        // Nearly collinear (1 mm off the line, under the 3 mm tolerance).
        let r = reduce(
            &pose,
            &[(-0.1, -0.05), (0.0, 0.001), (0.1, 0.05), (0.05, 0.024)],
        );
        assert_eq!(r.count(), ContactCount::Two);
        assert_eq!(vertex_set(&r), mm(&[(-100, -50), (100, 50)]));
        // 5 mm off the line: a real (thin) triangle.
        let r = reduce(&pose, &[(-0.1, -0.05), (0.0, 0.005), (0.1, 0.05)]);
        assert_eq!(r.count(), ContactCount::ThreeOrMore);
    }
}

#[test]
fn duplicate_contacts_merge() {
    for pose in poses() {
        // The same point ten times: one contact.
        let r = reduce(&pose, &[(0.05, 0.01); 10]);
        assert_eq!(r.count(), ContactCount::One);
        assert!((r.total_normal_force - 150.0).abs() < 1e-9);
        assert!((r.vertices.as_slice()[0].normal_force - 150.0).abs() < 1e-9);
        // A cluster within the 5 mm merge tolerance: one contact.
        let r = reduce(&pose, &[(0.05, 0.01), (0.052, 0.011), (0.049, 0.013)]);
        assert_eq!(r.count(), ContactCount::One);
        // Two clusters: two contacts.
        let r = reduce(
            &pose,
            &[
                (0.05, 0.01),
                (0.052, 0.011),
                (-0.05, -0.01),
                (-0.051, -0.012),
            ],
        );
        assert_eq!(r.count(), ContactCount::Two);
    }
}

#[test]
fn reduction_ignores_pulling_and_off_plane_points() {
    let pose = Isometry3::identity();
    let mut r = ContactReducer::new(ReductionSettings::default()).unwrap();
    let mut out = ReducedContacts::default();
    let obs = [
        ContactObservation::new(Point3::new(0.0, 0.0, 0.0), Vector3::new(0.0, 0.0, 10.0)),
        // Pulling force: not a contact.
        ContactObservation::new(Point3::new(0.1, 0.0, 0.0), Vector3::new(0.0, 0.0, -1.0)),
        // 5 cm above the sole plane (e.g. the ankle): not a sole contact.
        ContactObservation::new(Point3::new(0.1, 0.05, 0.05), Vector3::new(0.0, 0.0, 10.0)),
    ];
    r.reduce(&pose, &obs, &mut out).unwrap();
    assert_eq!(out.count(), ContactCount::One);
    assert_eq!((out.accepted, out.ignored), (1, 2));
}

#[test]
fn many_contacts_keep_the_hull_and_thin_it_to_capacity() {
    // 400 points on a circle of radius 6 cm (more than the buffer, all on the hull) plus
    // 2000 inside: the result has MAX_SUPPORT vertices, all on the circle, spread around it.
    let mut pts = Vec::new();
    for k in 0..400 {
        let a = k as f64 * std::f64::consts::TAU / 400.0;
        pts.push((0.06 * a.cos(), 0.06 * a.sin()));
    }
    for k in 0..2000 {
        let a = k as f64 * 0.7;
        let rr = 0.05 * ((k % 97) as f64 / 97.0);
        pts.push((rr * a.cos(), rr * a.sin()));
    }
    let pose = Isometry3::identity();
    let mut red = ContactReducer::new(ReductionSettings::default()).unwrap();
    let mut out = ReducedContacts::default();
    red.reduce(&pose, &observe(&pose, &pts), &mut out).unwrap();
    assert_eq!(out.vertices.len(), foot_compliance::MAX_SUPPORT);
    for v in out.vertices.iter() {
        assert!((v.sole.coords.norm() - 0.06).abs() < 1e-9);
    }
    let (pp, n) = out.sole_points();
    let area = foot_compliance::geometry::polygon_area(&pp[..n]);
    // A regular octagon of radius 6 cm has area 2√2 r² = 0.01018; thinning keeps it close.
    assert!(area > 0.0095, "{area}");
}
