//! The contact-point heuristics of Sec. 3.2: which sole extremes to drive to the ground
//! when fewer than three contacts are found (Eq. 17 for one contact, Eq. 18-19 for two).

use nalgebra::Point2;

use crate::contacts::{ContactCount, ReducedContacts};
use crate::geometry::{EXTREMES, SoleGeometry, hull_area, triangle_area};

/// A set of sole extremes (indices into [`SoleGeometry::extremes`]) as a bit mask.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
pub struct ExtremeSet(u8);

impl ExtremeSet {
    /// The empty set.
    pub const EMPTY: Self = Self(0);

    /// The set of the given indices (indices ≥ 4 are ignored).
    pub fn of(indices: &[usize]) -> Self {
        let mut s = Self::EMPTY;
        for &i in indices {
            s.insert(i);
        }
        s
    }
    /// Every extreme.
    pub fn all() -> Self {
        Self((1 << EXTREMES) - 1)
    }
    /// Adds extreme `i`.
    pub fn insert(&mut self, i: usize) {
        if i < EXTREMES {
            self.0 |= 1 << i;
        }
    }
    /// Removes extreme `i`.
    pub fn remove(&mut self, i: usize) {
        if i < EXTREMES {
            self.0 &= !(1 << i);
        }
    }
    /// True when `i` is in the set.
    pub fn contains(self, i: usize) -> bool {
        i < EXTREMES && self.0 & (1 << i) != 0
    }
    /// Number of extremes in the set.
    pub fn len(self) -> usize {
        self.0.count_ones() as usize
    }
    /// True when empty.
    pub fn is_empty(self) -> bool {
        self.0 == 0
    }
    /// The set minus `other`.
    pub fn minus(self, other: Self) -> Self {
        Self(self.0 & !other.0)
    }
    /// The indices in increasing order.
    pub fn iter(self) -> impl Iterator<Item = usize> {
        (0..EXTREMES).filter(move |&i| self.contains(i))
    }
    /// The bit mask (bit i = extreme i).
    pub fn bits(self) -> u8 {
        self.0
    }
}

/// The case of Sec. 3.2 that was taken, with the numbers that decided it (for logging).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub enum ContactCase {
    /// No contact: nothing to decide.
    #[default]
    NoContact,
    /// One contact (Fig. 2a): the four triangle areas A_i of Eq. (17), A_i built on the
    /// extremes (i, i+1 mod 4); `edge` is the index of the largest, whose two extremes go down.
    OneContact {
        /// A_1..A_4 of Eq. (17) (m²).
        areas: [f64; EXTREMES],
        /// Index i of the largest triangle.
        edge: usize,
    },
    /// Two contacts, one extreme alone on one side of L (Fig. 2b): the three others go down.
    TwoContactsThreeDown {
        /// The extreme alone on its side.
        lone: usize,
    },
    /// Two contacts, two extremes on each side of L (Fig. 2c): the side whose quadrilateral
    /// with the contact points has the larger area goes down.
    TwoContactsTwoDown {
        /// Quadrilateral areas of the side with φ > 0 and of the side with φ < 0 (m²).
        areas: [f64; 2],
    },
    /// Two contacts whose line L passes through extremes (e.g. contacts along a sole edge):
    /// of the two sides, the one whose hull with the contact points is larger goes down.
    TwoContactsOnLine {
        /// Hull areas of the φ > 0 side and of the φ < 0 side (m²).
        areas: [f64; 2],
        /// Extremes within the tolerance of L (they stay where they are).
        on_line: ExtremeSet,
    },
    /// Three or more non-collinear contacts: supported, stop.
    Supported {
        /// Number of hull vertices.
        contacts: usize,
    },
}

/// The heuristic's answer: the case and the extremes to drive to the ground.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Decision {
    /// The case taken and its numbers.
    pub case: ContactCase,
    /// The extremes whose z is driven to the ground.
    pub extremes: ExtremeSet,
}

/// One contact (Eq. 17): of the four triangles (p_c, p_i, p_{i+1}), the two extremes of the
/// largest go to the ground. Ties go to the lowest index.
pub fn one_contact(extremes: &[Point2<f64>; EXTREMES], contact: Point2<f64>) -> Decision {
    let areas: [f64; EXTREMES] =
        core::array::from_fn(|i| triangle_area(contact, extremes[i], extremes[(i + 1) % EXTREMES]));
    let mut edge = 0;
    for i in 1..EXTREMES {
        if areas[i] > areas[edge] {
            edge = i;
        }
    }
    Decision {
        case: ContactCase::OneContact { areas, edge },
        extremes: ExtremeSet::of(&[edge, (edge + 1) % EXTREMES]),
    }
}

/// Signed side of extreme `e` with respect to the line L through `c1`, `c2`, computed as in
/// Eq. (18)-(19): v = c1 − c2, θ = atan2(v_y, v_x), v_i = e − c2 rotated by −θ; the rotated
/// y component is the signed distance to L and φ = atan2(v^f_y, v^f_x) has its sign.
/// (The paper speaks of aligning L with "the vertical"; rotating by −θ aligns it with the
/// x axis, which is what the sign of φ tests.) Returns (v^f_x, v^f_y).
pub fn rotate_to_line(c1: Point2<f64>, c2: Point2<f64>, e: Point2<f64>) -> (f64, f64) {
    let v = c1 - c2;
    let theta = v.y.atan2(v.x);
    let vi = e - c2;
    let (s, c) = (-theta).sin_cos();
    let vfx = vi.x * c - vi.y * s; // Eq. (18)
    let vfy = vi.x * s + vi.y * c; // Eq. (19)
    (vfx, vfy)
}

/// Two contacts (Eq. 18-19, Fig. 2b-c). Extremes within `on_line_tolerance` of L are on the
/// line and are never driven. One extreme alone against three: the three go down (Fig. 2b).
/// Two against two: the side whose quadrilateral with the contacts is larger (Fig. 2c).
/// Any other split (L through extremes): the side with the larger hull with the contacts.
/// Ties go to the φ > 0 side.
pub fn two_contacts(
    extremes: &[Point2<f64>; EXTREMES],
    c1: Point2<f64>,
    c2: Point2<f64>,
    on_line_tolerance: f64,
) -> Decision {
    let mut pos = ExtremeSet::EMPTY;
    let mut neg = ExtremeSet::EMPTY;
    let mut on_line = ExtremeSet::EMPTY;
    for (i, &e) in extremes.iter().enumerate() {
        let (vfx, vfy) = rotate_to_line(c1, c2, e);
        let phi = vfy.atan2(vfx);
        if vfy.abs() <= on_line_tolerance {
            on_line.insert(i);
        } else if phi > 0.0 {
            pos.insert(i);
        } else {
            neg.insert(i);
        }
    }
    let side_area = |set: ExtremeSet| {
        let mut pts = [c1; 2 + EXTREMES];
        pts[1] = c2;
        let mut n = 2;
        for i in set.iter() {
            pts[n] = extremes[i];
            n += 1;
        }
        hull_area(&pts[..n])
    };
    match (pos.len(), neg.len()) {
        (1, 3) => Decision {
            case: ContactCase::TwoContactsThreeDown {
                lone: pos.iter().next().unwrap_or(0),
            },
            extremes: neg,
        },
        (3, 1) => Decision {
            case: ContactCase::TwoContactsThreeDown {
                lone: neg.iter().next().unwrap_or(0),
            },
            extremes: pos,
        },
        (2, 2) => {
            let areas = [side_area(pos), side_area(neg)];
            Decision {
                case: ContactCase::TwoContactsTwoDown { areas },
                extremes: if areas[0] >= areas[1] { pos } else { neg },
            }
        }
        _ => {
            let areas = [side_area(pos), side_area(neg)];
            Decision {
                case: ContactCase::TwoContactsOnLine { areas, on_line },
                extremes: if areas[0] >= areas[1] { pos } else { neg },
            }
        }
    }
}

/// The whole heuristic of Sec. 3.2 on reduced contacts: none → nothing, one → Eq. (17),
/// two (or collinear) → Eq. (18)-(19), three or more non-collinear → supported.
pub fn decide(sole: &SoleGeometry, contacts: &ReducedContacts, on_line_tolerance: f64) -> Decision {
    let v = contacts.vertices.as_slice();
    match contacts.count() {
        ContactCount::None => Decision::default(),
        ContactCount::One => one_contact(sole.extremes(), v[0].sole),
        ContactCount::Two => two_contacts(sole.extremes(), v[0].sole, v[1].sole, on_line_tolerance),
        ContactCount::ThreeOrMore => Decision {
            case: ContactCase::Supported { contacts: v.len() },
            extremes: ExtremeSet::EMPTY,
        },
    }
}

/// Final support area area(hull(contacts ∪ chosen extremes)) — the quantity the heuristic
/// tries to make large (used by the tests' brute force and for logging).
pub fn support_area(sole: &SoleGeometry, contacts: &[Point2<f64>], chosen: ExtremeSet) -> f64 {
    let mut pts = [Point2::origin(); 16];
    let mut n = 0;
    for &c in contacts.iter().take(16 - EXTREMES) {
        pts[n] = c;
        n += 1;
    }
    for i in chosen.iter() {
        pts[n] = sole.extremes()[i];
        n += 1;
    }
    hull_area(&pts[..n])
}
