//! The 12-DOF three-dimensional frame element (Euler-Bernoulli bending in two planes, axial,
//! Saint-Venant torsion; no shear deformation), in global coordinates.
//!
//! Node DOF order: `ux uy uz rx ry rz`. Local axes: `x` from node 1 to node 2; `z` the
//! component of the reference direction `up` normal to `x` (the panel normal, global z, for
//! the members of a flat panel); `y = z cross x`. `iy` is the second moment about local `y`
//! (bending in the local x-z plane: out of the panel plane), `iz` about local `z` (bending in
//! the panel plane). Reference: Przemieniecki, "Theory of Matrix Structural Analysis" (1968),
//! section 5.6, the element matrix (5.116) with the shear terms set to zero.

/// An isotropic linear-elastic material (Pa).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Material {
    /// Young's modulus, Pa.
    pub e_pa: f64,
    /// Shear modulus, Pa.
    pub g_pa: f64,
}

/// Aluminium 7050 (plate, T7451), typical handbook moduli: E = 71.7 GPa, G = 26.9 GPa.
pub const AL7050: Material = Material {
    e_pa: 71.7e9,
    g_pa: 26.9e9,
};

/// Section properties of a member (SI).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Section {
    /// Area, m^2.
    pub area_m2: f64,
    /// Second moment about local y (out-of-plane bending), m^4.
    pub iy_m4: f64,
    /// Second moment about local z (in-plane bending), m^4.
    pub iz_m4: f64,
    /// Torsion constant, m^4.
    pub j_m4: f64,
}

/// A 12 x 12 element matrix.
pub type Mat12 = [[f64; 12]; 12];

fn cross(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    ]
}

fn norm(a: [f64; 3]) -> f64 {
    (a[0] * a[0] + a[1] * a[1] + a[2] * a[2]).sqrt()
}

fn scale(a: [f64; 3], s: f64) -> [f64; 3] {
    [a[0] * s, a[1] * s, a[2] * s]
}

/// The element stiffness in its local axes (length `l`).
pub fn local_stiffness(mat: &Material, sec: &Section, l: f64) -> Mat12 {
    let mut k = [[0.0; 12]; 12];
    let ea = mat.e_pa * sec.area_m2 / l;
    let gj = mat.g_pa * sec.j_m4 / l;
    let mut put = |i: usize, j: usize, v: f64| {
        k[i][j] = v;
        k[j][i] = v;
    };
    put(0, 0, ea);
    put(6, 6, ea);
    put(0, 6, -ea);
    put(3, 3, gj);
    put(9, 9, gj);
    put(3, 9, -gj);
    // Bending in the local x-y plane (uy, rz), about z.
    let b = mat.e_pa * sec.iz_m4 / (l * l * l);
    put(1, 1, 12.0 * b);
    put(7, 7, 12.0 * b);
    put(1, 7, -12.0 * b);
    put(1, 5, 6.0 * l * b);
    put(1, 11, 6.0 * l * b);
    put(7, 5, -6.0 * l * b);
    put(7, 11, -6.0 * l * b);
    put(5, 5, 4.0 * l * l * b);
    put(11, 11, 4.0 * l * l * b);
    put(5, 11, 2.0 * l * l * b);
    // Bending in the local x-z plane (uz, ry), about y: the rotation sign flips.
    let b = mat.e_pa * sec.iy_m4 / (l * l * l);
    put(2, 2, 12.0 * b);
    put(8, 8, 12.0 * b);
    put(2, 8, -12.0 * b);
    put(2, 4, -6.0 * l * b);
    put(2, 10, -6.0 * l * b);
    put(8, 4, 6.0 * l * b);
    put(8, 10, 6.0 * l * b);
    put(4, 4, 4.0 * l * l * b);
    put(10, 10, 4.0 * l * l * b);
    put(4, 10, 2.0 * l * l * b);
    k
}

/// The rows of the local axes in global coordinates, or `None` for coincident nodes or `up`
/// along the member.
pub fn local_axes(p1: [f64; 3], p2: [f64; 3], up: [f64; 3]) -> Option<[[f64; 3]; 3]> {
    let d = [p2[0] - p1[0], p2[1] - p1[1], p2[2] - p1[2]];
    let l = norm(d);
    if l == 0.0 {
        return None;
    }
    let ex = scale(d, 1.0 / l);
    let y = cross(up, ex);
    let ny = norm(y);
    if ny < 1e-9 * norm(up) {
        return None;
    }
    let ey = scale(y, 1.0 / ny);
    let ez = cross(ex, ey);
    Some([ex, ey, ez])
}

/// The element stiffness in global coordinates, `T^t k T`, with its length; `None` for a
/// degenerate member (see [`local_axes`]).
pub fn global_stiffness(
    mat: &Material,
    sec: &Section,
    p1: [f64; 3],
    p2: [f64; 3],
    up: [f64; 3],
) -> Option<Mat12> {
    let r = local_axes(p1, p2, up)?;
    let l = norm([p2[0] - p1[0], p2[1] - p1[1], p2[2] - p1[2]]);
    let kl = local_stiffness(mat, sec, l);
    // T is block diagonal with R on each 3 x 3 block: (T^t k T)[a][b] over blocks.
    let mut kr = [[0.0; 12]; 12]; // k T
    for i in 0..12 {
        for bj in 0..4 {
            for c in 0..3 {
                let mut s = 0.0;
                for m in 0..3 {
                    s += kl[i][bj * 3 + m] * r[m][c];
                }
                kr[i][bj * 3 + c] = s;
            }
        }
    }
    let mut kg = [[0.0; 12]; 12];
    for bi in 0..4 {
        for a in 0..3 {
            for j in 0..12 {
                let mut s = 0.0;
                for m in 0..3 {
                    s += r[m][a] * kr[bi * 3 + m][j];
                }
                kg[bi * 3 + a][j] = s;
            }
        }
    }
    Some(kg)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::fe::dense::Cholesky;

    const SEC: Section = Section {
        area_m2: 4.0e-4,
        iy_m4: 3.0e-8,
        iz_m4: 7.0e-8,
        j_m4: 5.0e-8,
    };

    /// Tip displacements of a cantilever (node 1 clamped) under a tip load `f` (global).
    fn cantilever(p2: [f64; 3], up: [f64; 3], f: [f64; 6]) -> Vec<f64> {
        let k = global_stiffness(&AL7050, &SEC, [0.0; 3], p2, up).unwrap();
        let kff: Vec<Vec<f64>> = (6..12).map(|i| k[i][6..12].to_vec()).collect();
        Cholesky::new(&kff).unwrap().solve(&f)
    }

    fn close(a: f64, b: f64) -> bool {
        (a - b).abs() <= 1e-12 * b.abs().max(1e-300)
    }

    #[test]
    fn cantilever_tip_deflection_and_twist_match_closed_forms() {
        let (l, p, t) = (1.3, 250.0, 40.0);
        let (e, g) = (AL7050.e_pa, AL7050.g_pa);
        // Along global x with up = z: local y = global y, local z = global z.
        let u = cantilever([l, 0.0, 0.0], [0.0, 0.0, 1.0], [0.0, 0.0, p, 0.0, 0.0, 0.0]);
        assert!(close(u[2], p * l.powi(3) / (3.0 * e * SEC.iy_m4)), "{u:?}");
        // Tip rotation of the same load: -P L^2 / (2 E I) about y (z up, x along).
        assert!(close(u[4], -p * l * l / (2.0 * e * SEC.iy_m4)), "{u:?}");
        let u = cantilever([l, 0.0, 0.0], [0.0, 0.0, 1.0], [0.0, p, 0.0, 0.0, 0.0, 0.0]);
        assert!(close(u[1], p * l.powi(3) / (3.0 * e * SEC.iz_m4)), "{u:?}");
        let u = cantilever([l, 0.0, 0.0], [0.0, 0.0, 1.0], [p, 0.0, 0.0, t, 0.0, 0.0]);
        assert!(close(u[0], p * l / (e * SEC.area_m2)), "{u:?}");
        assert!(close(u[3], t * l / (g * SEC.j_m4)), "{u:?}");
        // A member along a skew direction: the load normal to it in the plane of `up`.
        let d = [0.6, -0.8, 0.0];
        let end = scale(d, l);
        let u = cantilever(end, [0.0, 0.0, 1.0], [0.0, 0.0, p, 0.0, 0.0, 0.0]);
        assert!(close(u[2], p * l.powi(3) / (3.0 * e * SEC.iy_m4)), "{u:?}");
        let ts = scale(d, t);
        let u = cantilever(end, [0.0, 0.0, 1.0], [0.0, 0.0, 0.0, ts[0], ts[1], ts[2]]);
        let twist = u[3] * d[0] + u[4] * d[1];
        assert!(close(twist, t * l / (g * SEC.j_m4)), "{u:?}");
    }

    #[test]
    fn symmetric_with_six_rigid_body_modes() {
        let (p1, p2) = ([0.1, 0.2, -0.3], [0.9, 1.4, 0.2]);
        let k = global_stiffness(&AL7050, &SEC, p1, p2, [0.0, 0.0, 1.0]).unwrap();
        let big = k.iter().flatten().fold(0.0f64, |m, v| m.max(v.abs()));
        for i in 0..12 {
            for j in 0..12 {
                assert!((k[i][j] - k[j][i]).abs() <= 1e-12 * big);
            }
        }
        // Rigid motion (t, w): u = t + w x p, rotation w; no force.
        for m in 0..6 {
            let mut tw = [0.0; 6];
            tw[m] = 1.0;
            let (t, w) = ([tw[0], tw[1], tw[2]], [tw[3], tw[4], tw[5]]);
            let mut q = [0.0; 12];
            for (n, p) in [p1, p2].iter().enumerate() {
                let wp = cross(w, *p);
                for c in 0..3 {
                    q[n * 6 + c] = t[c] + wp[c];
                    q[n * 6 + 3 + c] = w[c];
                }
            }
            for row in &k {
                let f: f64 = row.iter().zip(&q).map(|(a, b)| a * b).sum();
                assert!(f.abs() <= 1e-9 * big, "mode {m}: {f}");
            }
        }
        assert!(local_axes(p1, p1, [0.0, 0.0, 1.0]).is_none());
        assert!(local_axes([0.0; 3], [0.0, 0.0, 2.0], [0.0, 0.0, 1.0]).is_none());
    }
}
