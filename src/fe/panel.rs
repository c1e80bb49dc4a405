//! A flat panel as a grillage of frame elements, condensed to its attachment DOFs: the
//! stiffness influence coefficient method of the paper's section 2, done as an exact Guyan
//! reduction of the assembled stiffness onto the retained DOFs.
//!
//! The panel lies in the plane z = 0 over `chord` (x) by `span` (y). Spanwise members (spars
//! and skin strips) run along y at every chord station, chordwise members (ribs and skin
//! strips) along x at every span station; they meet at the grid nodes. Each member stands for
//! the two skins over its tributary width `b` (half the distance to the neighbouring stations
//! on each side), `depth` apart, plus a web: the front and rear spars (the chord's edges) a
//! spar web, every chordwise member a rib web. Per member (ours, from thin-walled section
//! theory):
//! - area `A = 2 t b + t_w h`;
//! - out-of-plane bending `Iy = 2 t b (h/2)^2 + t_w h^3 / 12` (the skins as flanges);
//! - in-plane bending `Iz = 2 t b^3 / 12`;
//! - torsion `J = t b h^2`: a closed two-skin cell of width `b` has `J = 2 t b h^2`, shared
//!   equally by the spanwise and the chordwise members that carry the plate's twist.
//!
//! Fittings (roller axles, actuator lugs, other attachment points) are rigid offsets: a
//! fitting point at `(x, y, z)` is rigidly tied to the panel node at `(x, y, 0)`, which must
//! be a grid node (the chord and span stations are placed so). The fitting point becomes the
//! node's independent point (the panel node follows it: `u_node = u_fit + theta x r`,
//! `theta_node = theta_fit`), so its translations can be retained. A fitting may hold some of
//! its components at zero (a constraint: e.g. a track's side faces holding the spanwise
//! translation of one roller). Every DOF that is neither retained nor held is interior and
//! condensed out; the interior block must be nonsingular, so every rigid-body motion of the
//! panel must move a retained or held DOF (that is why roller and actuator fittings sit
//! below the panel: an offset turns the pitch about the fitting line into fore-aft motion of
//! the fittings). This is checked before the reduction.

use super::dense::Cholesky;
use super::frame::{Material, Section, global_stiffness};

/// The skins, webs and depth of a panel's structure (m).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PanelStructure {
    /// Thickness of each of the two skins, m.
    pub skin_m: f64,
    /// Distance between the skins' mid-planes (the box depth), m.
    pub depth_m: f64,
    /// Web thickness of the front and rear spars, m.
    pub spar_web_m: f64,
    /// Web thickness of the ribs (every chordwise member), m.
    pub rib_web_m: f64,
}

/// A rigid fitting: the point and the components it holds at zero.
#[derive(Debug, Clone, PartialEq)]
pub struct Fitting {
    /// Grid id of the fitting point (names its DOFs `GRID:COMPONENT`).
    pub grid: u32,
    /// The fitting point (m); the panel node it is tied to is `(x, y, 0)`.
    pub at: [f64; 3],
    /// Components (1..6) held at zero (constraints), e.g. `[2]` for the spanwise translation.
    pub held: Vec<u8>,
}

/// A flat panel model: outline, mesh, material, structure, fittings and retained DOFs.
#[derive(Debug, Clone, PartialEq)]
pub struct PanelModel {
    /// Chordwise extent, x from .. to (m).
    pub chord: (f64, f64),
    /// Spanwise extent, y from .. to (m).
    pub span: (f64, f64),
    /// Uniform divisions (chordwise, spanwise) before the fitting stations are placed.
    pub divisions: (usize, usize),
    /// The material.
    pub material: Material,
    /// The structure.
    pub structure: PanelStructure,
    /// The fittings.
    pub fittings: Vec<Fitting>,
    /// The retained DOFs `(grid, component)`, in the order of the condensed matrix; each grid
    /// a fitting's, each component 1..6.
    pub retained: Vec<(u32, u8)>,
}

/// The panel model's stiffness condensed onto its retained DOFs (N/m for translations).
#[derive(Debug, Clone, PartialEq)]
pub struct Retained {
    /// The retained DOFs, in the model's order.
    pub labels: Vec<(u32, u8)>,
    /// The dense matrix in that order (N/m, N or N m for rotation components).
    pub k: Vec<Vec<f64>>,
    /// Number of grid nodes of the mesh.
    pub nodes: usize,
    /// Number of DOFs of the assembled model (before holding and condensation).
    pub dofs: usize,
}

/// Why a panel model cannot be built or condensed.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum FeError {
    /// Something in the model description is invalid.
    #[error("{0}")]
    Invalid(String),
    /// A rigid-body motion of the panel moves no retained or held DOF.
    #[error(
        "the interior block is singular: the panel can move as a rigid body ({0}) without \
         moving any retained or held DOF; retain or hold a DOF that this motion moves"
    )]
    RigidBodyMode(String),
    /// Every retained motion is a rigid-body motion: the condensed stiffness is zero.
    #[error(
        "the condensed stiffness is zero (largest entry {largest:.3e} of the retained DOFs' \
         unreduced diagonal): the {retained} retained DOFs are all moved by the {modes} \
         rigid-body motions the held DOFs leave, so the supports are statically determinate \
         and the panel's stiffness never acts; retain more DOFs than rigid-body motions"
    )]
    NoDeformation {
        /// Number of retained DOFs.
        retained: usize,
        /// Number of rigid-body motions left by the held DOFs.
        modes: usize,
        /// The largest condensed entry relative to the largest unreduced retained diagonal.
        largest: f64,
    },
    /// The interior stiffness is singular for another reason (a mechanism in the structure).
    #[error("the interior stiffness is singular at {0}: the structure has a mechanism")]
    Singular(String),
}

/// A condensed matrix whose largest entry is below this fraction of the retained DOFs'
/// unreduced diagonal is round-off: every retained motion is rigid.
pub const NO_DEFORMATION: f64 = 1e-9;

/// Stations from `a` to `b`: `n` uniform divisions, then each required coordinate moved onto
/// the nearest interior station not yet moved (or inserted when that is an end).
fn stations(a: f64, b: f64, n: usize, required: &[f64]) -> Vec<f64> {
    let n = n.max(1);
    let mut s: Vec<f64> = (0..=n).map(|i| a + (b - a) * i as f64 / n as f64).collect();
    let mut moved = vec![false; s.len()];
    moved[0] = true;
    moved[n] = true;
    let tol = 1e-9 * (b - a).abs();
    for &r in required {
        if s.iter().any(|x| (x - r).abs() <= tol) {
            continue;
        }
        let nearest = (0..s.len())
            .min_by(|&i, &j| (s[i] - r).abs().total_cmp(&(s[j] - r).abs()))
            .unwrap();
        if moved[nearest] {
            let at = s.partition_point(|x| *x < r);
            s.insert(at, r);
            moved.insert(at, true);
        } else {
            s[nearest] = r;
            moved[nearest] = true;
        }
    }
    s
}

/// Tributary widths of stations: half the distance to each neighbour.
fn tributary(s: &[f64]) -> Vec<f64> {
    (0..s.len())
        .map(|i| {
            let lo = if i > 0 { s[i] - s[i - 1] } else { 0.0 };
            let hi = if i + 1 < s.len() {
                s[i + 1] - s[i]
            } else {
                0.0
            };
            0.5 * (lo + hi)
        })
        .collect()
}

fn member(st: &PanelStructure, b: f64, web: f64) -> Section {
    let (t, h) = (st.skin_m, st.depth_m);
    Section {
        area_m2: 2.0 * t * b + web * h,
        iy_m4: 2.0 * t * b * (h / 2.0) * (h / 2.0) + web * h * h * h / 12.0,
        iz_m4: 2.0 * t * b * b * b / 12.0,
        j_m4: t * b * h * h,
    }
}

/// The six rigid-body motions (3 translations, 3 rotations about the origin scaled by
/// `len`), as displacement of component `c` (1..6) of point `p`.
fn rigid(mode: usize, p: [f64; 3], c: u8, len: f64) -> f64 {
    let (t, w) = if mode < 3 {
        let mut t = [0.0; 3];
        t[mode] = 1.0;
        (t, [0.0; 3])
    } else {
        let mut w = [0.0; 3];
        w[mode - 3] = 1.0 / len;
        ([0.0; 3], w)
    };
    let wp = [
        w[1] * p[2] - w[2] * p[1],
        w[2] * p[0] - w[0] * p[2],
        w[0] * p[1] - w[1] * p[0],
    ];
    match c {
        1..=3 => t[c as usize - 1] + wp[c as usize - 1],
        _ => w[c as usize - 4],
    }
}

const MOTION: [&str; 6] = [
    "translation x",
    "translation y",
    "translation z",
    "rotation about x",
    "rotation about y",
    "rotation about z",
];

/// The assembled model: the stiffness over the independent DOFs, with where each came from.
struct Assembled {
    k: Vec<Vec<f64>>,
    /// Per independent DOF: (point, component 1..6, grid of a fitting or None).
    dof_of: Vec<([f64; 3], u8, Option<u32>)>,
    nodes: usize,
}

fn validate(m: &PanelModel) -> Result<(), FeError> {
    let bad = |s: String| Err(FeError::Invalid(s));
    let positive = |v: f64| v.is_finite() && v > 0.0;
    let finite = [m.chord.0, m.chord.1, m.span.0, m.span.1]
        .iter()
        .all(|v| v.is_finite());
    if !finite || m.chord.1 <= m.chord.0 || m.span.1 <= m.span.0 {
        return bad(format!(
            "the panel outline must have chord.1 > chord.0 and span.1 > span.0, got chord {:?}, \
             span {:?}",
            m.chord, m.span
        ));
    }
    let st = &m.structure;
    if !(positive(m.material.e_pa)
        && positive(m.material.g_pa)
        && positive(st.skin_m)
        && positive(st.depth_m)
        && st.spar_web_m >= 0.0
        && st.rib_web_m >= 0.0)
    {
        return bad("moduli, skin thickness and depth must be positive, webs >= 0".into());
    }
    if m.divisions.0 == 0 || m.divisions.1 == 0 {
        return bad("the mesh needs at least one division each way".into());
    }
    for (i, f) in m.fittings.iter().enumerate() {
        let [x, y, z] = f.at;
        let tol = 1e-9;
        if !(x.is_finite() && y.is_finite() && z.is_finite())
            || x < m.chord.0 - tol
            || x > m.chord.1 + tol
            || y < m.span.0 - tol
            || y > m.span.1 + tol
        {
            return bad(format!(
                "fitting {} at ({x}, {y}, {z}) is not over the panel (x {:?}, y {:?})",
                f.grid, m.chord, m.span
            ));
        }
        if let Some(g) = m.fittings[..i].iter().find(|g| g.grid == f.grid) {
            return bad(format!("grid {} is used by two fittings", g.grid));
        }
        if let Some(g) = m.fittings[..i]
            .iter()
            .find(|g| (g.at[0] - x).abs() < tol && (g.at[1] - y).abs() < tol)
        {
            return bad(format!(
                "fittings {} and {} are tied to the same panel node ({x}, {y})",
                g.grid, f.grid
            ));
        }
        if f.held.iter().any(|c| !(1..=6).contains(c)) {
            return bad(format!("fitting {}: held components are 1..6", f.grid));
        }
    }
    for (i, &(g, c)) in m.retained.iter().enumerate() {
        let Some(f) = m.fittings.iter().find(|f| f.grid == g) else {
            return bad(format!("retained DOF {g}:{c} names no fitting"));
        };
        if !(1..=6).contains(&c) {
            return bad(format!("retained DOF {g}:{c}: components are 1..6"));
        }
        if f.held.contains(&c) {
            return bad(format!("DOF {g}:{c} is both retained and held"));
        }
        if m.retained[..i].contains(&(g, c)) {
            return bad(format!("DOF {g}:{c} is retained twice"));
        }
    }
    Ok(())
}

fn assemble(m: &PanelModel) -> Assembled {
    let xs_req: Vec<f64> = m.fittings.iter().map(|f| f.at[0]).collect();
    let ys_req: Vec<f64> = m.fittings.iter().map(|f| f.at[1]).collect();
    let xs = stations(m.chord.0, m.chord.1, m.divisions.0, &xs_req);
    let ys = stations(m.span.0, m.span.1, m.divisions.1, &ys_req);
    let (bx, by) = (tributary(&xs), tributary(&ys));
    let (nx, ny) = (xs.len(), ys.len());
    let node = |i: usize, j: usize| i * ny + j;
    let nodes = nx * ny;
    // Each node: its independent point and the offset to it (the fitting's, or none).
    let mut point: Vec<[f64; 3]> = Vec::with_capacity(nodes);
    let mut grid_of: Vec<Option<u32>> = vec![None; nodes];
    for &x in &xs {
        for &y in &ys {
            point.push([x, y, 0.0]);
        }
    }
    let tol = 1e-9 * (m.chord.1 - m.chord.0).max(m.span.1 - m.span.0);
    for f in &m.fittings {
        let i = xs.iter().position(|x| (x - f.at[0]).abs() <= tol).unwrap();
        let j = ys.iter().position(|y| (y - f.at[1]).abs() <= tol).unwrap();
        point[node(i, j)] = f.at;
        grid_of[node(i, j)] = Some(f.grid);
    }
    let n = 6 * nodes;
    let mut k = vec![vec![0.0; n]; n];
    // T (6 x 6) of a node: its DOFs from its independent point's.
    let transform = |a: usize, p: [f64; 3]| {
        let q = point[a];
        let r = [p[0] - q[0], p[1] - q[1], p[2] - q[2]];
        let mut t = [[0.0; 6]; 6];
        for d in 0..6 {
            t[d][d] = 1.0;
        }
        // theta x r rows: x: ry*rz' - ..., written as u += A theta.
        t[0][4] = r[2];
        t[0][5] = -r[1];
        t[1][3] = -r[2];
        t[1][5] = r[0];
        t[2][3] = r[1];
        t[2][4] = -r[0];
        t
    };
    let up = [0.0, 0.0, 1.0];
    let add = |a: usize, b: usize, sec: &Section, k: &mut Vec<Vec<f64>>| {
        let (pa, pb) = (panel_point(&xs, &ys, ny, a), panel_point(&xs, &ys, ny, b));
        let ke = global_stiffness(&m.material, sec, pa, pb, up).expect("distinct stations");
        let ts = [transform(a, pa), transform(b, pb)];
        let idx = [a, b];
        // K[ia][ib] += Ta^t ke[a][b] Tb
        for (ea, ta) in ts.iter().enumerate() {
            for (eb, tb) in ts.iter().enumerate() {
                let mut kt = [[0.0; 6]; 6];
                for r in 0..6 {
                    for c in 0..6 {
                        let mut s = 0.0;
                        for q in 0..6 {
                            s += ke[ea * 6 + r][eb * 6 + q] * tb[q][c];
                        }
                        kt[r][c] = s;
                    }
                }
                for r in 0..6 {
                    for c in 0..6 {
                        let mut s = 0.0;
                        for q in 0..6 {
                            s += ta[q][r] * kt[q][c];
                        }
                        k[idx[ea] * 6 + r][idx[eb] * 6 + c] += s;
                    }
                }
            }
        }
    };
    let st = &m.structure;
    for i in 0..nx {
        let web = if i == 0 || i == nx - 1 {
            st.spar_web_m
        } else {
            0.0
        };
        let sec = member(st, bx[i], web);
        for j in 0..ny - 1 {
            add(node(i, j), node(i, j + 1), &sec, &mut k);
        }
    }
    for j in 0..ny {
        let sec = member(st, by[j], st.rib_web_m);
        for i in 0..nx - 1 {
            add(node(i, j), node(i + 1, j), &sec, &mut k);
        }
    }
    let dof_of = (0..n)
        .map(|d| (point[d / 6], (d % 6 + 1) as u8, grid_of[d / 6]))
        .collect();
    Assembled { k, dof_of, nodes }
}

fn panel_point(xs: &[f64], ys: &[f64], ny: usize, a: usize) -> [f64; 3] {
    [xs[a / ny], ys[a % ny], 0.0]
}

/// Build the panel, check that the interior block is nonsingular and condense onto the
/// retained DOFs: `K_red = K_rr - K_ri K_ii^-1 K_ir`.
pub fn condense(m: &PanelModel) -> Result<Retained, FeError> {
    validate(m)?;
    let a = assemble(m);
    let n = a.k.len();
    let mut retained = Vec::with_capacity(m.retained.len());
    for &(g, c) in &m.retained {
        retained.push(
            a.dof_of
                .iter()
                .position(|d| d.1 == c && d.2 == Some(g))
                .unwrap(),
        );
    }
    let mut held = Vec::new();
    for f in &m.fittings {
        for &c in &f.held {
            held.push(
                a.dof_of
                    .iter()
                    .position(|d| d.1 == c && d.2 == Some(f.grid))
                    .unwrap(),
            );
        }
    }
    // Rigid-body modes that move no retained or held DOF: the null space of their motions
    // there (rotations scaled by the panel size so the six columns compare).
    let len = (m.chord.1 - m.chord.0).max(m.span.1 - m.span.0);
    let fixed: Vec<usize> = retained.iter().chain(&held).copied().collect();
    let mut gram = nalgebra::Matrix6::<f64>::zeros();
    for &d in &fixed {
        let (p, c, _) = a.dof_of[d];
        let row: [f64; 6] = std::array::from_fn(|mode| rigid(mode, p, c, len));
        for i in 0..6 {
            for j in 0..6 {
                gram[(i, j)] += row[i] * row[j];
            }
        }
    }
    let eig = gram.symmetric_eigen();
    let top = eig.eigenvalues.max().max(1.0);
    for (i, &ev) in eig.eigenvalues.iter().enumerate() {
        if ev <= 1e-10 * top {
            let v = eig.eigenvectors.column(i);
            let big = v[v.iamax()];
            let parts: Vec<String> = (0..6)
                .filter(|&k| v[k].abs() > 1e-3 * big.abs())
                .map(|k| format!("{} {:.3}", MOTION[k], v[k] / big))
                .collect();
            return Err(FeError::RigidBodyMode(parts.join(" + ")));
        }
    }
    let mut is_fixed = vec![false; n];
    for &d in &fixed {
        is_fixed[d] = true;
    }
    let interior: Vec<usize> = (0..n).filter(|&d| !is_fixed[d]).collect();
    let kii: Vec<Vec<f64>> = interior
        .iter()
        .map(|&r| interior.iter().map(|&c| a.k[r][c]).collect())
        .collect();
    let chol = Cholesky::new(&kii).map_err(|e| {
        let (p, c, _) = a.dof_of[interior[e.index]];
        FeError::Singular(format!(
            "the point ({}, {}, {}) component {c} (pivot {:.2e} of its diagonal)",
            p[0], p[1], p[2], e.ratio
        ))
    })?;
    let r = retained.len();
    let mut k = vec![vec![0.0; r]; r];
    for (cj, &dj) in retained.iter().enumerate() {
        let rhs: Vec<f64> = interior.iter().map(|&i| a.k[i][dj]).collect();
        let x = chol.solve(&rhs);
        for (ri, &di) in retained.iter().enumerate() {
            let mut s = 0.0;
            for (q, &i) in interior.iter().enumerate() {
                s += a.k[di][i] * x[q];
            }
            k[ri][cj] = a.k[di][dj] - s;
        }
    }
    // A reduction that is all round-off: no deformation mode reaches the retained DOFs.
    let scale = retained.iter().fold(0.0f64, |s, &d| s.max(a.k[d][d].abs()));
    let largest = k.iter().flatten().fold(0.0f64, |s, v| s.max(v.abs())) / scale;
    if largest <= NO_DEFORMATION {
        let mut held_gram = nalgebra::Matrix6::<f64>::zeros();
        for &d in &held {
            let (p, c, _) = a.dof_of[d];
            let row: [f64; 6] = std::array::from_fn(|mode| rigid(mode, p, c, len));
            for i in 0..6 {
                for j in 0..6 {
                    held_gram[(i, j)] += row[i] * row[j];
                }
            }
        }
        let ev = held_gram.symmetric_eigen().eigenvalues;
        let modes = ev
            .iter()
            .filter(|&&e| e <= 1e-10 * ev.max().max(1.0))
            .count();
        return Err(FeError::NoDeformation {
            retained: r,
            modes,
            largest,
        });
    }
    Ok(Retained {
        labels: m.retained.clone(),
        k,
        nodes: a.nodes,
        dofs: n,
    })
}

/// A DOF of the assembled model: the grid of its fitting (`None` for a panel node) and its
/// component 1..6.
pub type DofOf = (Option<u32>, u8);

/// The assembled stiffness of the model over its independent DOFs, with each DOF's grid (a
/// fitting's, or `None`) and component, for checks against the reduction.
pub fn assembled(m: &PanelModel) -> Result<(Vec<Vec<f64>>, Vec<DofOf>), FeError> {
    validate(m)?;
    let a = assemble(m);
    Ok((a.k, a.dof_of.iter().map(|d| (d.2, d.1)).collect()))
}

impl PanelModel {
    /// A panel with no fittings yet.
    pub fn bare(
        chord: (f64, f64),
        span: (f64, f64),
        divisions: (usize, usize),
        material: Material,
        structure: PanelStructure,
    ) -> PanelModel {
        PanelModel {
            chord,
            span,
            divisions,
            material,
            structure,
            fittings: Vec::new(),
            retained: Vec::new(),
        }
    }

    /// The generic flap or slat: N rollers and M actuators at the given fitting points.
    /// Roller `i` (from 0) is grid `101 + i`, retained along the track (x) and normal to it
    /// (z); actuator `j` is grid `201 + j`, retained along x; the roller `hold_spanwise` has
    /// its spanwise translation held by its track's side faces (the other tracks let the
    /// panel slide spanwise). Retained order: the rollers' x, the rollers' z, the actuators'
    /// x, then whatever was retained before.
    pub fn with_rollers_and_actuators(
        mut self,
        rollers: &[[f64; 3]],
        actuators: &[[f64; 3]],
        hold_spanwise: usize,
    ) -> PanelModel {
        let before = std::mem::take(&mut self.retained);
        for (i, &at) in rollers.iter().enumerate() {
            let grid = 101 + i as u32;
            let held = if i == hold_spanwise { vec![2] } else { vec![] };
            self.fittings.push(Fitting { grid, at, held });
            self.retained.push((grid, 1));
        }
        for i in 0..rollers.len() {
            self.retained.push((101 + i as u32, 3));
        }
        for (j, &at) in actuators.iter().enumerate() {
            let grid = 201 + j as u32;
            self.fittings.push(Fitting {
                grid,
                at,
                held: vec![],
            });
            self.retained.push((grid, 1));
        }
        self.retained.extend(before);
        self
    }
}

#[cfg(test)]
mod tests;
