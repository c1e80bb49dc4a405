//! Lane arithmetic for the evaluation kernel: `N` samples side by side.
//!
//! The assembly is evaluated by one generic kernel (`eval.rs`) over `L<N>`, a plain array of `N`
//! f64 values with element-wise operations. `L<1>` is the single-sample evaluation; `L<4>` runs
//! four Monte Carlo samples through the same plan in one pass, which the compiler turns into
//! vector instructions (the plan's dispatch, index look-ups and loads are paid once per four
//! samples). Every operation is element-wise and written in one fixed order, so lane `i` of an
//! `L<4>` evaluation has exactly the bits of the `L<1>` evaluation of sample `i`; where the scalar
//! code branches on a value (a series below a threshold, the longest edge of a triangle), the
//! kernel either takes the branch when all lanes agree or selects per lane.
//!
//! Vectors are `[L<N>; 3]`, matrices `[[L<N>; 3]; 3]` (row-major), with the same summation order
//! as nalgebra's small fixed-size kernels: `((a0 b0 + a1 b1) + a2 b2)`.

use std::ops::{Add, AddAssign, Div, Mul, Neg, Sub};

/// `N` f64 values, one per sample.
#[derive(Debug, Clone, Copy, PartialEq)]
#[repr(transparent)]
pub struct L<const N: usize>(pub [f64; N]);

impl<const N: usize> L<N> {
    /// Every lane `x`.
    #[inline(always)]
    pub fn splat(x: f64) -> Self {
        L([x; N])
    }

    /// `f` applied to every lane.
    #[inline(always)]
    pub fn map(self, f: impl Fn(f64) -> f64) -> Self {
        let mut r = self;
        for x in &mut r.0 {
            *x = f(*x);
        }
        r
    }

    /// `f` applied lane by lane to `self` and `o`.
    #[inline(always)]
    pub fn zip(self, o: Self, f: impl Fn(f64, f64) -> f64) -> Self {
        let mut r = self;
        for i in 0..N {
            r.0[i] = f(self.0[i], o.0[i]);
        }
        r
    }

    /// Whether `p` holds in any lane.
    #[inline(always)]
    pub fn any(self, p: impl Fn(f64) -> bool) -> bool {
        self.0.iter().any(|&x| p(x))
    }

    /// Whether `p` holds in every lane.
    #[inline(always)]
    pub fn all(self, p: impl Fn(f64) -> bool) -> bool {
        self.0.iter().all(|&x| p(x))
    }

    /// Square root per lane.
    #[inline(always)]
    pub fn sqrt(self) -> Self {
        self.map(f64::sqrt)
    }

    /// Absolute value per lane.
    #[inline(always)]
    pub fn abs(self) -> Self {
        self.map(f64::abs)
    }

    /// `f64::max` per lane (a NaN lane takes `x`).
    #[inline(always)]
    pub fn max(self, x: f64) -> Self {
        self.map(|v| v.max(x))
    }
}

macro_rules! lane_op {
    ($tr:ident, $f:ident, $op:tt) => {
        impl<const N: usize> $tr for L<N> {
            type Output = L<N>;
            #[inline(always)]
            fn $f(self, o: L<N>) -> L<N> {
                let mut r = self;
                for i in 0..N {
                    r.0[i] = self.0[i] $op o.0[i];
                }
                r
            }
        }
        impl<const N: usize> $tr<f64> for L<N> {
            type Output = L<N>;
            #[inline(always)]
            fn $f(self, o: f64) -> L<N> {
                let mut r = self;
                for i in 0..N {
                    r.0[i] = self.0[i] $op o;
                }
                r
            }
        }
    };
}
lane_op!(Add, add, +);
lane_op!(Sub, sub, -);
lane_op!(Mul, mul, *);
lane_op!(Div, div, /);

macro_rules! scalar_lane_op {
    ($tr:ident, $f:ident, $op:tt) => {
        impl<const N: usize> $tr<L<N>> for f64 {
            type Output = L<N>;
            #[inline(always)]
            fn $f(self, o: L<N>) -> L<N> {
                let mut r = o;
                for i in 0..N {
                    r.0[i] = self $op o.0[i];
                }
                r
            }
        }
    };
}
scalar_lane_op!(Add, add, +);
scalar_lane_op!(Sub, sub, -);
scalar_lane_op!(Mul, mul, *);
scalar_lane_op!(Div, div, /);

impl<const N: usize> Neg for L<N> {
    type Output = L<N>;
    #[inline(always)]
    fn neg(self) -> L<N> {
        self.map(|x| -x)
    }
}

impl<const N: usize> AddAssign for L<N> {
    #[inline(always)]
    fn add_assign(&mut self, o: L<N>) {
        *self = *self + o;
    }
}

/// A vector, one per lane.
pub type V3<const N: usize> = [L<N>; 3];
/// A row-major 3 x 3 matrix, one per lane.
pub type M3<const N: usize> = [[L<N>; 3]; 3];

/// Per-lane choice: `a` where `take_a` is set, else `b`.
#[inline(always)]
pub fn select<const N: usize>(take_a: [bool; N], a: L<N>, b: L<N>) -> L<N> {
    let mut r = b;
    for i in 0..N {
        if take_a[i] {
            r.0[i] = a.0[i];
        }
    }
    r
}

/// Per-lane choice of vectors.
#[inline(always)]
pub fn select3<const N: usize>(take_a: [bool; N], a: &V3<N>, b: &V3<N>) -> V3<N> {
    [
        select(take_a, a[0], b[0]),
        select(take_a, a[1], b[1]),
        select(take_a, a[2], b[2]),
    ]
}

/// Every lane the constant vector `v`.
#[inline(always)]
pub fn splat3<const N: usize>(v: &[f64; 3]) -> V3<N> {
    [L::splat(v[0]), L::splat(v[1]), L::splat(v[2])]
}

/// `a + b`.
#[inline(always)]
pub fn add3<const N: usize>(a: &V3<N>, b: &V3<N>) -> V3<N> {
    [a[0] + b[0], a[1] + b[1], a[2] + b[2]]
}

/// `a - b`.
#[inline(always)]
pub fn sub3<const N: usize>(a: &V3<N>, b: &V3<N>) -> V3<N> {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}

/// `a * s`.
#[inline(always)]
pub fn scale3<const N: usize>(a: &V3<N>, s: L<N>) -> V3<N> {
    [a[0] * s, a[1] * s, a[2] * s]
}

/// `a / s`.
#[inline(always)]
pub fn div3<const N: usize>(a: &V3<N>, s: L<N>) -> V3<N> {
    [a[0] / s, a[1] / s, a[2] / s]
}

/// `-a`.
#[inline(always)]
pub fn neg3<const N: usize>(a: &V3<N>) -> V3<N> {
    [-a[0], -a[1], -a[2]]
}

/// `a . b`.
#[inline(always)]
pub fn dot3<const N: usize>(a: &V3<N>, b: &V3<N>) -> L<N> {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

/// `a . c` with a constant `c`.
#[inline(always)]
pub fn dot3c<const N: usize>(a: &V3<N>, c: &[f64; 3]) -> L<N> {
    a[0] * c[0] + a[1] * c[1] + a[2] * c[2]
}

/// `|a|^2`.
#[inline(always)]
pub fn norm_sq3<const N: usize>(a: &V3<N>) -> L<N> {
    dot3(a, a)
}

/// `a x b`.
#[inline(always)]
pub fn cross3<const N: usize>(a: &V3<N>, b: &V3<N>) -> V3<N> {
    [
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    ]
}

/// `m v`.
#[inline(always)]
pub fn mat_vec<const N: usize>(m: &M3<N>, v: &V3<N>) -> V3<N> {
    let row = |i: usize| m[i][0] * v[0] + m[i][1] * v[1] + m[i][2] * v[2];
    [row(0), row(1), row(2)]
}

/// `m v` with a constant matrix.
#[inline(always)]
pub fn cmat_vec<const N: usize>(m: &[[f64; 3]; 3], v: &V3<N>) -> V3<N> {
    let row = |i: usize| v[0] * m[i][0] + v[1] * m[i][1] + v[2] * m[i][2];
    [row(0), row(1), row(2)]
}

/// `a b`.
#[inline(always)]
pub fn mat_mul<const N: usize>(a: &M3<N>, b: &M3<N>) -> M3<N> {
    let e = |i: usize, j: usize| a[i][0] * b[0][j] + a[i][1] * b[1][j] + a[i][2] * b[2][j];
    [
        [e(0, 0), e(0, 1), e(0, 2)],
        [e(1, 0), e(1, 1), e(1, 2)],
        [e(2, 0), e(2, 1), e(2, 2)],
    ]
}

/// `m^T`.
#[inline(always)]
pub fn transpose<const N: usize>(m: &M3<N>) -> M3<N> {
    [
        [m[0][0], m[1][0], m[2][0]],
        [m[0][1], m[1][1], m[2][1]],
        [m[0][2], m[1][2], m[2][2]],
    ]
}

/// Column `j` of `m`.
#[inline(always)]
pub fn column<const N: usize>(m: &M3<N>, j: usize) -> V3<N> {
    [m[0][j], m[1][j], m[2][j]]
}

/// Sets column `j` of `m` to `v`.
#[inline(always)]
pub fn set_column<const N: usize>(m: &mut M3<N>, j: usize, v: &V3<N>) {
    for i in 0..3 {
        m[i][j] = v[i];
    }
}

/// A set of columns of a rotation matrix (bit `j`: column `j`): the columns of a frame or pose
/// that the kernel reads, so the kernel computes only those.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct Cols(u8);

impl Cols {
    /// No column (a pose read for its translation only).
    pub const NONE: Cols = Cols(0);
    /// Column 0 (the x axis: a track's or slot's direction).
    pub const X: Cols = Cols(1);
    /// Column 2 (the z axis: a plane's normal, an axis's direction).
    pub const Z: Cols = Cols(4);
    /// Every column.
    pub const ALL: Cols = Cols(7);

    /// Whether column `j` (0..3) is in the set.
    #[inline(always)]
    pub fn has(self, j: usize) -> bool {
        self.0 >> j & 1 == 1
    }

    /// Whether every column of `o` is in the set.
    pub fn contains(self, o: Cols) -> bool {
        self.0 & o.0 == o.0
    }
}

impl std::ops::BitOr for Cols {
    type Output = Cols;
    fn bitor(self, o: Cols) -> Cols {
        Cols(self.0 | o.0)
    }
}

impl std::ops::BitOrAssign for Cols {
    fn bitor_assign(&mut self, o: Cols) {
        self.0 |= o.0;
    }
}

/// A rigid transform per lane: `x -> r x + t`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PoseL<const N: usize> {
    /// Rotation.
    pub r: M3<N>,
    /// Translation, m.
    pub t: V3<N>,
}

/// A constant rigid transform (a nominal feature frame).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Pose64 {
    /// Rotation (row-major).
    pub r: [[f64; 3]; 3],
    /// Translation, m.
    pub t: [f64; 3],
}

impl Pose64 {
    /// The same transform as a geometry pose.
    pub fn from_pose(p: &crate::geometry::Pose) -> Self {
        let (r, t) = (p.rot(), p.trans());
        Self {
            r: [0, 1, 2].map(|i| [0, 1, 2].map(|j| r[(i, j)])),
            t: [t.x, t.y, t.z],
        }
    }
}

impl<const N: usize> PoseL<N> {
    /// The identity in every lane.
    #[inline(always)]
    pub fn identity() -> Self {
        let (o, z) = (L::splat(1.0), L::splat(0.0));
        Self {
            r: [[o, z, z], [z, o, z], [z, z, o]],
            t: [z, z, z],
        }
    }

    /// Every lane the constant pose `p`.
    #[inline(always)]
    pub fn splat(p: &Pose64) -> Self {
        Self {
            r: [splat3(&p.r[0]), splat3(&p.r[1]), splat3(&p.r[2])],
            t: splat3(&p.t),
        }
    }

    /// `self * o` (apply `o` first).
    #[inline(always)]
    pub fn mul(&self, o: &PoseL<N>) -> PoseL<N> {
        let rt = mat_vec(&self.r, &o.t);
        PoseL {
            r: mat_mul(&self.r, &o.r),
            t: add3(&rt, &self.t),
        }
    }

    /// The inverse transform.
    #[inline(always)]
    pub fn inverse(&self) -> PoseL<N> {
        let rt = transpose(&self.r);
        PoseL {
            t: neg3(&mat_vec(&rt, &self.t)),
            r: rt,
        }
    }

    /// Lane `i` as a geometry pose.
    pub fn lane(&self, i: usize) -> crate::geometry::Pose {
        let r = nalgebra::Matrix3::from_fn(|a, b| self.r[a][b].0[i]);
        let t = nalgebra::Vector3::new(self.t[0].0[i], self.t[1].0[i], self.t[2].0[i]);
        crate::geometry::Pose::from_matrix_unchecked(r, t)
    }

    /// Sets lane `i` from a geometry pose.
    pub fn set_lane(&mut self, i: usize, p: &crate::geometry::Pose) {
        let (r, t) = (p.rot(), p.trans());
        for a in 0..3 {
            for b in 0..3 {
                self.r[a][b].0[i] = r[(a, b)];
            }
            self.t[a].0[i] = t[a];
        }
    }
}

/// The Rodrigues coefficients `(sin t / t, (1 - cos t) / t^2)` of the rotation vector `w`
/// (`t = |w|`), the exact counterpart of [`crate::geometry::exp_so3`]'s lane by lane: the series
/// below 0.01 rad when every lane is there, else each lane's own branch.
#[inline(always)]
pub fn so3_coefficients<const N: usize>(w: &V3<N>) -> (L<N>, L<N>) {
    let t2 = norm_sq3(w);
    if t2.all(|t| t < 1e-4) {
        (
            1.0 - t2 / 6.0 * (1.0 - t2 / 20.0 * (1.0 - t2 / 42.0)),
            0.5 - t2 / 24.0 * (1.0 - t2 / 30.0 * (1.0 - t2 / 56.0)),
        )
    } else {
        let mut a = L::splat(0.0);
        let mut b = L::splat(0.0);
        for i in 0..N {
            (a.0[i], b.0[i]) = crate::geometry::exp_so3_coefficients(t2.0[i]);
        }
        (a, b)
    }
}

/// Column `j` of the rotation matrix of `w` with its coefficients `(a, b)` from
/// [`so3_coefficients`]: each entry is the expression [`exp_so3`] computes for it, so a kernel
/// that reads only some columns computes only those, with the same bits.
#[inline(always)]
pub fn exp_so3_column<const N: usize>(w: &V3<N>, a: L<N>, b: L<N>, j: usize) -> V3<N> {
    let [x, y, z] = *w;
    match j {
        0 => [
            1.0 - b * (y * y + z * z),
            b * x * y + a * z,
            b * x * z - a * y,
        ],
        1 => [
            b * x * y - a * z,
            1.0 - b * (x * x + z * z),
            b * y * z + a * x,
        ],
        _ => [
            b * x * z + a * y,
            b * y * z - a * x,
            1.0 - b * (x * x + y * y),
        ],
    }
}

/// Rotation matrix of the rotation vector `w` (Rodrigues), the exact counterpart of
/// [`crate::geometry::exp_so3`] lane by lane (see [`so3_coefficients`]).
#[inline(always)]
pub fn exp_so3<const N: usize>(w: &V3<N>) -> M3<N> {
    let (a, b) = so3_coefficients(w);
    let (c0, c1, c2) = (
        exp_so3_column(w, a, b, 0),
        exp_so3_column(w, a, b, 1),
        exp_so3_column(w, a, b, 2),
    );
    [
        [c0[0], c1[0], c2[0]],
        [c0[1], c1[1], c2[1]],
        [c0[2], c1[2], c2[2]],
    ]
}

/// `(sin x, cos x)` per lane for `|x| <= pi/4`: the fdlibm kernels (k_sin.c, k_cos.c, Sun
/// Microsystems, freely distributable; as in musl's __sin.c and __cos.c with a zero tail), error
/// below one unit in the last place. Also the force solver's condensation kernel (one lane).
// The kernel coefficients are quoted digit for digit as fdlibm publishes them.
#[allow(clippy::excessive_precision)]
#[inline(always)]
pub(crate) fn sin_cos_kernel<const N: usize>(x: L<N>) -> (L<N>, L<N>) {
    const S1: f64 = -1.666_666_666_666_663_243_48e-1;
    const S2: f64 = 8.333_333_333_322_489_461_24e-3;
    const S3: f64 = -1.984_126_982_985_794_931_34e-4;
    const S4: f64 = 2.755_731_370_707_006_767_89e-6;
    const S5: f64 = -2.505_076_025_340_686_341_95e-8;
    const S6: f64 = 1.589_690_995_211_550_102_21e-10;
    const C1: f64 = 4.166_666_666_666_660_190_37e-2;
    const C2: f64 = -1.388_888_888_887_410_957_49e-3;
    const C3: f64 = 2.480_158_728_947_672_941_78e-5;
    const C4: f64 = -2.755_731_435_139_066_330_35e-7;
    const C5: f64 = 2.087_572_321_298_174_827_90e-9;
    const C6: f64 = -1.135_964_755_778_819_482_65e-11;
    let z = x * x;
    let w = z * z;
    let r = S2 + z * (S3 + z * S4) + z * w * (S5 + z * S6);
    let v = z * x;
    let sin = x + v * (S1 + z * r);
    let rc = z * (C1 + z * (C2 + z * C3)) + w * w * (C4 + z * (C5 + z * C6));
    let hz = 0.5 * z;
    let wc = 1.0 - hz;
    let cos = wc + (((1.0 - wc) - hz) + z * rc);
    (sin, cos)
}

/// `(sin 2 pi u, cos 2 pi u)` per lane for a fraction of a turn `u` (the angle of a float in
/// its disc; `u` in [0, 1) as drawn, any finite value works). The turn is reduced exactly to
/// the nearest quarter (`u - q/4` is exact in binary), the remaining angle of at most pi/4 goes
/// through [`sin_cos_kernel`], and the quarter turns are exact swaps and sign changes. Unlike a
/// libm call per lane this vectorises.
#[inline(always)]
pub fn sin_cos_turns<const N: usize>(u: L<N>) -> (L<N>, L<N>) {
    let q = (u * 4.0).map(f64::round);
    let (sin, cos) = sin_cos_kernel((u - q * 0.25) * std::f64::consts::TAU);
    // Quarter turns k = q mod 4 (exact for an integer q below 2^53; beyond, q is a multiple
    // of 4): (s, c) -> (c, -s) -> (-s, -c) -> (-c, s). Branch-free lane selects: the quadrant
    // is random, and the former match per lane (scalar, one unpredictable branch per lane) took
    // about 3 % of a study's wall time in a perf profile.
    let k = q - (q * 0.25).map(f64::floor) * 4.0;
    let swap: [bool; N] = std::array::from_fn(|i| k.0[i] == 1.0 || k.0[i] == 3.0);
    let neg_s: [bool; N] = std::array::from_fn(|i| k.0[i] >= 2.0);
    let neg_c: [bool; N] = std::array::from_fn(|i| k.0[i] == 1.0 || k.0[i] == 2.0);
    let s = select(swap, cos, sin);
    let c = select(swap, sin, cos);
    (select(neg_s, -s, s), select(neg_c, -c, c))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rotation_columns_are_the_geometry_rotation_and_rodrigues_closed_form() {
        // Reference 1 (bits): crate::geometry::exp_so3, the scalar rotation the kernel must
        // reproduce lane by lane. Reference 2 (value): Rodrigues' closed form
        // R = I + sin t K + (1 - cos t) K^2 for the unit axis k = w / t, K = [k]x, with std's
        // sin and cos. Mixed lanes (series and exact branch) and all lanes in the series.
        let axis = nalgebra::Vector3::new(0.36, -0.48, 0.8);
        for angles in [[1e-3, 0.5, 2.0, 0.0], [1e-3, 4e-3, 9e-3, 1e-6]] {
            let w: V3<4> = [0, 1, 2].map(|k| L(angles.map(|t| axis[k] * t)));
            let (a, b) = so3_coefficients(&w);
            let full = exp_so3(&w);
            for lane in 0..4 {
                let wl = nalgebra::Vector3::new(w[0].0[lane], w[1].0[lane], w[2].0[lane]);
                let scalar = crate::geometry::exp_so3(&wl);
                let t = angles[lane];
                let k = nalgebra::Matrix3::new(
                    0.0, -axis.z, axis.y, axis.z, 0.0, -axis.x, -axis.y, axis.x, 0.0,
                );
                let closed = nalgebra::Matrix3::identity() + k * t.sin() + k * k * (1.0 - t.cos());
                for j in 0..3 {
                    let c = exp_so3_column(&w, a, b, j);
                    for i in 0..3 {
                        assert_eq!(c[i].0[lane].to_bits(), scalar[(i, j)].to_bits());
                        assert_eq!(full[i][j].0[lane].to_bits(), scalar[(i, j)].to_bits());
                        assert!((c[i].0[lane] - closed[(i, j)]).abs() < 1e-15, "t = {t}");
                    }
                }
            }
        }
    }

    #[test]
    fn column_sets() {
        // Bit j stands for column j.
        let xz = Cols::X | Cols::Z;
        assert_eq!([0, 1, 2].map(|j| xz.has(j)), [true, false, true]);
        assert!(Cols::ALL.contains(xz) && xz.contains(Cols::Z) && !xz.contains(Cols::ALL));
        assert!(Cols::NONE.contains(Cols::NONE) && !Cols::NONE.has(0));
        let mut c = Cols::NONE;
        c |= Cols::X;
        assert_eq!(c, Cols::X);
    }

    #[test]
    fn sin_cos_turns_is_within_two_ulp_of_the_standard_library() {
        // Reference: std's sin_cos (within 1 ulp) at 2 pi u; the two can differ by the rounding
        // of 2 pi u itself (relative 2^-53 of the angle) plus the kernels' sub-ulp error.
        let mut worst: f64 = 0.0;
        for k in 0..100_000 {
            let u = (k as f64 + 0.37) / 100_000.0;
            let (s, c) = sin_cos_turns(L([u, -u, u + 3.0, 1.0 - u]));
            for (lane, uu) in [u, -u, u + 3.0, 1.0 - u].iter().enumerate() {
                // Whole turns off first (exact), so the reference angle is not rounded at 6 pi.
                let (es, ec) = (std::f64::consts::TAU * (uu - uu.round())).sin_cos();
                let tol = 4.0 * f64::EPSILON;
                worst = worst
                    .max((s.0[lane] - es).abs())
                    .max((c.0[lane] - ec).abs());
                assert!(
                    (s.0[lane] - es).abs() <= tol,
                    "sin at u = {uu}: {} vs {es}",
                    s.0[lane]
                );
                assert!(
                    (c.0[lane] - ec).abs() <= tol,
                    "cos at u = {uu}: {} vs {ec}",
                    c.0[lane]
                );
            }
        }
        assert!(
            worst > 0.0,
            "the kernels are not libm: some rounding must differ"
        );
        // Exact at the quarter turns.
        let (s, c) = sin_cos_turns(L([0.0, 0.25, 0.5, 0.75]));
        assert_eq!(s.0, [0.0, 1.0, -0.0, -1.0]);
        assert_eq!(c.0, [1.0, -0.0, -1.0, 0.0]);
    }
}
