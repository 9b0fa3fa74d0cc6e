//! Exact signs of geometric determinants on `f64` coordinates, for the convex hull.
//!
//! A floating-point filter answers when the rounded determinant is larger than its error bound;
//! otherwise the determinant is evaluated exactly with floating-point expansions (sums of
//! non-overlapping doubles: Shewchuk, "Adaptive precision floating-point arithmetic and fast
//! robust geometric predicates", Discrete & Computational Geometry 18(3), 1997, sections 2.2 to
//! 2.8: Two-Sum, Veltkamp/Dekker Two-Product, Grow-Expansion and Scale-Expansion).
//!
//! Preconditions (the hull guarantees them by scaling the points by a power of two, which is
//! exact): coordinates are finite with magnitude at most about 1, so that no product
//! overflows. The answer is exact unless an intermediate product underflows, which needs
//! coordinate differences below about `1e-100` (points that close are in practice equal).

use nalgebra::Point3;
use std::cmp::Ordering;

/// Unit roundoff of `f64` (`2^-53`).
const UNIT_ROUNDOFF: f64 = f64::EPSILON * 0.5;

/// `a + b = x + y` exactly, `x = fl(a + b)` (Knuth's Two-Sum, Shewchuk Theorem 7).
fn two_sum(a: f64, b: f64) -> (f64, f64) {
    let x = a + b;
    let b_virtual = x - a;
    let a_virtual = x - b_virtual;
    (x, (a - a_virtual) + (b - b_virtual))
}

/// Veltkamp's split of `a` into two 26-bit halves, `a = hi + lo` (Shewchuk Theorem 17).
fn split(a: f64) -> (f64, f64) {
    let c = 134_217_729.0 * a; // 2^27 + 1
    let hi = c - (c - a);
    (hi, a - hi)
}

/// `a * b = x + y` exactly, `x = fl(a * b)` (Dekker's Two-Product, Shewchuk Theorem 18).
fn two_product(a: f64, b: f64) -> (f64, f64) {
    let x = a * b;
    let (a_hi, a_lo) = split(a);
    let (b_hi, b_lo) = split(b);
    let err = x - a_hi * b_hi - a_lo * b_hi - a_hi * b_lo;
    (x, a_lo * b_lo - err)
}

/// An expansion: non-overlapping doubles by increasing magnitude, no zeros. Its sign is the
/// sign of its last (largest) component.
type Expansion = Vec<f64>;

/// `e + b` (Grow-Expansion, Shewchuk Theorem 10, with zero elimination).
fn grow(e: &[f64], b: f64) -> Expansion {
    let mut out = Vec::with_capacity(e.len() + 1);
    let mut q = b;
    for &c in e {
        let (sum, err) = two_sum(q, c);
        if err != 0.0 {
            out.push(err);
        }
        q = sum;
    }
    if q != 0.0 {
        out.push(q);
    }
    out
}

/// `e + f` (Expansion-Sum, Shewchuk Theorem 12: grow `e` by each component of `f`).
fn add(e: &[f64], f: &[f64]) -> Expansion {
    let mut acc: Expansion = e.to_vec();
    for &c in f {
        acc = grow(&acc, c);
    }
    acc
}

/// `e * b` (Scale-Expansion, Shewchuk Theorem 19, with zero elimination; Two-Sum in place of
/// Fast-Two-Sum gives the same result where the latter's precondition holds).
fn scale(e: &[f64], b: f64) -> Expansion {
    let mut out = Vec::with_capacity(2 * e.len());
    let Some((&first, rest)) = e.split_first() else {
        return out;
    };
    let (mut q, err) = two_product(first, b);
    if err != 0.0 {
        out.push(err);
    }
    for &c in rest {
        let (prod, prod_err) = two_product(c, b);
        let (sum, err) = two_sum(q, prod_err);
        if err != 0.0 {
            out.push(err);
        }
        let (sum2, err2) = two_sum(prod, sum);
        if err2 != 0.0 {
            out.push(err2);
        }
        q = sum2;
    }
    if q != 0.0 {
        out.push(q);
    }
    out
}

/// `e * f`: the sum of `e` scaled by each component of `f`.
fn mul(e: &[f64], f: &[f64]) -> Expansion {
    let mut acc = Expansion::new();
    for &c in f {
        acc = add(&acc, &scale(e, c));
    }
    acc
}

fn negate(e: &[f64]) -> Expansion {
    e.iter().map(|c| -c).collect()
}

/// `a - b` exactly, as an expansion of at most two components.
fn diff(a: f64, b: f64) -> Expansion {
    let (x, y) = two_sum(a, -b);
    [y, x].into_iter().filter(|c| *c != 0.0).collect()
}

fn sign(e: &[f64]) -> Ordering {
    e.last().map_or(Ordering::Equal, |c| c.total_cmp(&0.0))
}

/// `u_i * v_j - u_j * v_i` exactly, for exact expansions of the coordinates.
fn minor(ui: &[f64], uj: &[f64], vi: &[f64], vj: &[f64]) -> Expansion {
    add(&mul(ui, vj), &negate(&mul(uj, vi)))
}

fn exact_diffs(a: &Point3<f64>, b: &Point3<f64>) -> [Expansion; 3] {
    [diff(b.x, a.x), diff(b.y, a.y), diff(b.z, a.z)]
}

/// Sign of `det[b - a, c - a, d - a] = (b - a) . ((c - a) x (d - a))`: `Greater` when `d`
/// lies on the side of the plane `a b c` that its normal `(b - a) x (c - a)` points to (`a b
/// c` counter-clockwise seen from `d`), `Equal` when the four points are coplanar.
pub(crate) fn orient3d(
    a: &Point3<f64>,
    b: &Point3<f64>,
    c: &Point3<f64>,
    d: &Point3<f64>,
) -> Ordering {
    let u = b - a;
    let v = c - a;
    let w = d - a;
    let (m_x, m_y, m_z) = (
        v.y * w.z - v.z * w.y,
        v.z * w.x - v.x * w.z,
        v.x * w.y - v.y * w.x,
    );
    let det = u.x * m_x + u.y * m_y + u.z * m_z;
    let permanent = u.x.abs() * ((v.y * w.z).abs() + (v.z * w.y).abs())
        + u.y.abs() * ((v.z * w.x).abs() + (v.x * w.z).abs())
        + u.z.abs() * ((v.x * w.y).abs() + (v.y * w.x).abs());
    // Each monomial of the rounded determinant carries at most eight roundings (three
    // differences, two products, the minor's subtraction, two sums), so the error is below
    // `(8 u + O(u^2)) * permanent`; 9 u covers the second-order terms. Below 1e-290 the bound
    // would not cover underflow, so those cases go to the exact evaluation.
    let bound = 9.0 * UNIT_ROUNDOFF * permanent;
    if det.abs() > bound && permanent > 1e-290 {
        return det.total_cmp(&0.0);
    }
    let [ux, uy, uz] = exact_diffs(a, b);
    let [vx, vy, vz] = exact_diffs(a, c);
    let [wx, wy, wz] = exact_diffs(a, d);
    let det = add(
        &add(
            &mul(&ux, &minor(&vy, &vz, &wy, &wz)),
            &mul(&uy, &minor(&vz, &vx, &wz, &wx)),
        ),
        &mul(&uz, &minor(&vx, &vy, &wx, &wy)),
    );
    sign(&det)
}

/// Whether `a`, `b`, `c` lie exactly on one line (or coincide): `(b - a) x (c - a) = 0`.
pub(crate) fn collinear(a: &Point3<f64>, b: &Point3<f64>, c: &Point3<f64>) -> bool {
    let [ux, uy, uz] = exact_diffs(a, b);
    let [vx, vy, vz] = exact_diffs(a, c);
    minor(&uy, &uz, &vy, &vz).is_empty()
        && minor(&uz, &ux, &vz, &vx).is_empty()
        && minor(&ux, &uy, &vx, &vy).is_empty()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn orientation_of_a_unit_tetrahedron() {
        let o = Point3::origin();
        let (x, y, z) = (
            Point3::new(1.0, 0.0, 0.0),
            Point3::new(0.0, 1.0, 0.0),
            Point3::new(0.0, 0.0, 1.0),
        );
        assert_eq!(orient3d(&o, &x, &y, &z), Ordering::Greater);
        assert_eq!(orient3d(&o, &y, &x, &z), Ordering::Less);
        assert_eq!(
            orient3d(&o, &x, &y, &Point3::new(0.3, 0.7, 0.0)),
            Ordering::Equal
        );
    }

    #[test]
    fn exact_where_the_rounded_determinant_is_wrong() {
        // Points on the plane x + y + z = 1 built from binary fractions stay exactly coplanar;
        // nudging the fourth one by one ulp off the plane must be detected, near 1 and near
        // 2^-40, where the rounded determinant is pure noise.
        for s in [1.0, 2f64.powi(-40)] {
            let a = Point3::new(0.5, 0.25, 0.25) * s;
            let b = Point3::new(0.125, 0.75, 0.125) * s;
            let c = Point3::new(0.375, 0.125, 0.5) * s;
            let d = Point3::new(0.0625, 0.4375, 0.5) * s;
            assert_eq!(orient3d(&a, &b, &c, &d), Ordering::Equal);
            let up = Point3::new(d.x, d.y, f64::from_bits(d.z.to_bits() + 1));
            let down = Point3::new(d.x, d.y, f64::from_bits(d.z.to_bits() - 1));
            let n = (b - a).cross(&(c - a));
            let expect = if n.z > 0.0 {
                Ordering::Greater
            } else {
                Ordering::Less
            };
            assert_eq!(orient3d(&a, &b, &c, &up), expect);
            assert_eq!(orient3d(&a, &b, &c, &down), expect.reverse());
        }
    }

    #[test]
    fn collinear_is_exact() {
        let a = Point3::new(0.1, 0.2, 0.3);
        let b = Point3::new(0.1, 0.2, 0.3);
        let c = Point3::new(0.7, -0.2, 0.0);
        assert!(collinear(&a, &b, &c));
        let p = Point3::new(0.5, 0.25, 0.125);
        let q = Point3::new(1.0, 0.5, 0.25);
        let r = Point3::new(1.5, 0.75, 0.375);
        assert!(collinear(&p, &q, &r));
        let r1 = Point3::new(1.5, 0.75, f64::from_bits(0.375f64.to_bits() + 1));
        assert!(!collinear(&p, &q, &r1));
    }

    proptest::proptest! {
        #![proptest_config(proptest::prelude::ProptestConfig::with_cases(
            std::env::var("PROPTEST_CASES").ok().and_then(|s| s.parse().ok()).unwrap_or(256)
        ))]
        /// On small integers (exact in f64) the determinant is computed exactly in i64.
        #[test]
        fn orient3d_matches_integer_determinant(c in proptest::collection::vec(-6i64..6, 12)) {
            let p = |k: usize| Point3::new(c[k] as f64, c[k + 1] as f64, c[k + 2] as f64);
            let d = |k: usize, j: usize| c[k + j] - c[j];
            let det = d(3, 0) * (d(6, 1) * d(9, 2) - d(6, 2) * d(9, 1))
                + d(3, 1) * (d(6, 2) * d(9, 0) - d(6, 0) * d(9, 2))
                + d(3, 2) * (d(6, 0) * d(9, 1) - d(6, 1) * d(9, 0));
            // Scaled by 2^-60 the exact path must still agree (products need expansions then).
            for s in [1.0, 2f64.powi(-60)] {
                let q = |k: usize| p(k) * s;
                proptest::prop_assert_eq!(orient3d(&q(0), &q(3), &q(6), &q(9)), det.cmp(&0));
            }
        }

        /// Rounded coordinates near a plane: the sign agrees with a shifted, exactly
        /// representable evaluation computed in i128 on the doubles' integer mantissas.
        #[test]
        fn orient3d_matches_i128_on_fine_grid(c in proptest::collection::vec(-(1i64 << 30)..(1i64 << 30), 12)) {
            let s = 2f64.powi(-30);
            let p = |k: usize| Point3::new(c[k] as f64 * s, c[k + 1] as f64 * s, c[k + 2] as f64 * s);
            let d = |k: usize, j: usize| (c[k + j] - c[j]) as i128;
            let det = d(3, 0) * (d(6, 1) * d(9, 2) - d(6, 2) * d(9, 1))
                + d(3, 1) * (d(6, 2) * d(9, 0) - d(6, 0) * d(9, 2))
                + d(3, 2) * (d(6, 0) * d(9, 1) - d(6, 1) * d(9, 0));
            proptest::prop_assert_eq!(orient3d(&p(0), &p(3), &p(6), &p(9)), det.cmp(&0));
            // Make the fourth point exactly coplanar: d = a + (b - a) + (c - a) on the grid.
            let cop: Vec<i64> = (0..3).map(|j| c[3 + j] + c[6 + j] - c[j]).collect();
            let e = Point3::new(cop[0] as f64 * s, cop[1] as f64 * s, cop[2] as f64 * s);
            proptest::prop_assert_eq!(orient3d(&p(0), &p(3), &p(6), &e), Ordering::Equal);
            // One grid step off that plane along z: det[u, v, u + v + z] = (u x v)_z, tiny
            // against the permanent, so only the exact path can get it right.
            let off = Point3::new(e.x, e.y, e.z + s);
            let cross_z = d(3, 0) * d(6, 1) - d(3, 1) * d(6, 0);
            proptest::prop_assert_eq!(orient3d(&p(0), &p(3), &p(6), &off), cross_z.cmp(&0));
        }
    }
}
