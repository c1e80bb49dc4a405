//! The panel stiffness matrix condensed to the attachment degrees of freedom (paper section 2,
//! Table 1), validated once at load time.
//!
//! A mechanism has `N` rollers and `M` actuators ([`Layout`]), and the matrix may hold further
//! DOFs that are neither (hinge fittings, extra attachment points): those are free (no external
//! force) and are condensed out here, once, so the solver works on the `2N + M` attachment DOFs.
//! Condensing them first is exact: a track rotation mixes only a roller's own along-track and
//! normal DOFs, so it commutes with the static condensation of the extras.
//!
//! Canonical DOF order inside flapstack: the `N` roller along-track DOFs, the `N` roller normal
//! DOFs, the `M` actuator DOFs, then the extras. Values are N/m. For the paper's panel (Table 1)
//! that is `v1..v4`, `w1..w4`, `v7, v8`: rollers 1 left-front, 2 right-front, 3 right-aft,
//! 4 left-aft; actuator 1 (paper `v7`) on the left side with rollers 1 and 4.

use nalgebra::{DMatrix, DVector, SymmetricEigen};

use super::dims::{MAX_ACTUATORS, MAX_ROLLERS};

/// Number of rollers of the paper's panel (the layout of its specialised fast path).
pub const N_ROLLERS: usize = 4;
/// Number of actuators of the paper's panel.
pub const N_ACTUATORS: usize = 2;
/// Number of attachment DOFs of the paper's panel.
pub const N_DOF: usize = 2 * N_ROLLERS + N_ACTUATORS;

/// A 10 x 10 matrix in the paper's canonical DOF order.
pub type Matrix10 = nalgebra::SMatrix<f64, N_DOF, N_DOF>;

/// Relative asymmetry (of the largest entry) above which a matrix is rejected.
pub const SYMMETRY_TOLERANCE: f64 = 1e-6;
/// Relative negative eigenvalue (of the largest) above which a matrix is rejected.
pub const NEGATIVE_EIGEN_TOLERANCE: f64 = 1e-6;
/// Residual (of the largest entry) up to which a rigid-body residual or a negative eigenvalue
/// is called the rounding of a printed matrix (six significant digits leave about 1e-6).
pub const ROUNDING_RESIDUAL: f64 = 1e-5;
/// Condition number of the free block above which a warning is given.
pub const KUU_CONDITION_WARNING: f64 = 1e8;

/// How many DOFs of each role a panel matrix has, in canonical order.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub struct Layout {
    /// Rollers (one per track): an along-track and a normal DOF each.
    pub rollers: usize,
    /// Actuators: one DOF each, along the deployment direction.
    pub actuators: usize,
    /// Free DOFs that are neither (condensed out at load time).
    pub extras: usize,
}

impl Layout {
    /// The paper's panel: 4 rollers, 2 actuators, no extras.
    pub const PAPER: Layout = Layout {
        rollers: N_ROLLERS,
        actuators: N_ACTUATORS,
        extras: 0,
    };

    /// All DOFs of the matrix.
    pub fn dofs(&self) -> usize {
        2 * self.rollers + self.actuators + self.extras
    }

    /// The attachment DOFs the solver works on (`2N + M`).
    pub fn attached(&self) -> usize {
        2 * self.rollers + self.actuators
    }

    /// Canonical index of roller `i`'s along-track DOF.
    pub fn along(&self, i: usize) -> usize {
        i
    }

    /// Canonical index of roller `i`'s normal DOF.
    pub fn normal(&self, i: usize) -> usize {
        self.rollers + i
    }

    /// Canonical index of actuator `a`'s DOF.
    pub fn actuator(&self, a: usize) -> usize {
        2 * self.rollers + a
    }

    /// Canonical indices of the free set condensed per sample and at load time: the
    /// along-track roller DOFs and the extras.
    fn free(&self) -> Vec<usize> {
        (0..self.rollers)
            .chain(self.attached()..self.dofs())
            .collect()
    }
}

/// Why a stiffness matrix is not usable.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum StiffnessError {
    /// The roles do not describe a mechanism flapstack can solve.
    #[error("{0}")]
    Layout(String),
    /// An entry is NaN or infinite.
    #[error("entry ({row}, {col}) is not a finite number")]
    NotFinite {
        /// Row (canonical index).
        row: usize,
        /// Column (canonical index).
        col: usize,
    },
    /// `K[row][col]` and `K[col][row]` differ by more than the tolerance.
    #[error(
        "matrix is not symmetric: entry ({row}, {col}) is {a} N/m but ({col}, {row}) is {b} N/m; \
         the difference is {rel:.3e} of the largest entry (tolerance {tol:.0e})"
    )]
    NotSymmetric {
        /// Row (canonical index).
        row: usize,
        /// Column (canonical index).
        col: usize,
        /// K[row][col], N/m.
        a: f64,
        /// K[col][row], N/m.
        b: f64,
        /// Difference relative to the largest entry.
        rel: f64,
        /// Tolerance used.
        tol: f64,
    },
    /// The matrix is all zeros.
    #[error("matrix is zero")]
    Zero,
    /// The matrix has a clearly negative eigenvalue: it would create energy.
    #[error(
        "matrix is not positive semi-definite: eigenvalue {value:.4e} N/m is {rel:.3e} of the \
         largest (tolerance {tol:.0e}); a stiffness matrix stores energy, it never releases it"
    )]
    Indefinite {
        /// The most negative eigenvalue, N/m.
        value: f64,
        /// Its size relative to the largest eigenvalue.
        rel: f64,
        /// Tolerance used.
        tol: f64,
    },
    /// The free block (roller along-track DOFs and extras, condensed out) is singular.
    #[error(
        "the free block (the roller along-track DOFs and the extra DOFs, which the solver \
         condenses out) is singular or not positive definite (smallest eigenvalue {min_eig:.4e} \
         N/m): the panel has a mode that moves {} with no stiffness while the actuators are \
         held; every along-track motion must be restrained by the panel through the actuators, \
         and every extra DOF by the panel",
        dofs.join(", ")
    )]
    SingularFree {
        /// Smallest eigenvalue of the free block, N/m.
        min_eig: f64,
        /// DOF names that the zero-stiffness mode moves.
        dofs: Vec<String>,
    },
}

/// Figures about a stiffness matrix that an engineer should see (reported, not hidden).
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct StiffnessDiagnostics {
    /// Largest absolute entry, N/m.
    pub max_abs_entry_n_per_m: f64,
    /// Largest |K_ij - K_ji|, N/m (the matrix is symmetrised after the check).
    pub symmetry_error_n_per_m: f64,
    /// Largest |K r| for r = a unit rigid translation along the tracks (all along-track and
    /// actuator DOFs = 1 m, extras condensed out), N. Zero for an exact stiffness matrix;
    /// non-zero from rounding of a table.
    pub along_track_residual_n: f64,
    /// Canonical index of the DOF where the along-track residual is largest.
    pub along_track_residual_dof: usize,
    /// Largest |K r| for r = a unit rigid translation normal to the panel (all roller normal
    /// DOFs = 1 m, extras condensed out), N.
    pub normal_residual_n: f64,
    /// Smallest eigenvalue of K, N/m (slightly negative for a rounded table).
    pub min_eigenvalue_n_per_m: f64,
    /// Largest eigenvalue of K, N/m.
    pub max_eigenvalue_n_per_m: f64,
    /// Condition number of the free block (along-track DOFs and extras) that static
    /// condensation inverts.
    pub kuu_condition: f64,
    /// Numerical rank of the roller-normal block Kww after the extras are condensed out (1 for
    /// a panel whose only normal energy is twist, as the paper's Table 1).
    pub kww_rank: usize,
}

/// A validated panel stiffness matrix in canonical DOF order, N/m, symmetric.
#[derive(Debug, Clone, PartialEq)]
pub struct PanelStiffness {
    k: DMatrix<f64>,
    names: Vec<String>,
    layout: Layout,
    reduced: DMatrix<f64>,
    diagnostics: StiffnessDiagnostics,
}

/// A figure that is suspicious but not fatal, or the rounding residual of a published table.
#[derive(Debug, Clone, PartialEq)]
pub struct StiffnessWarning {
    /// What the warning is about, in words, with the figure.
    pub message: String,
    /// The figure is within the rounding of a printed matrix (at most [`ROUNDING_RESIDUAL`]
    /// of the largest entry, or symmetrised within [`SYMMETRY_TOLERANCE`]): a fact about the
    /// input, nothing to act on.
    pub rounding: bool,
}

fn eig_min_max(m: &DMatrix<f64>) -> (f64, f64) {
    let e = SymmetricEigen::new(m.clone()).eigenvalues;
    (
        e.iter().cloned().fold(f64::INFINITY, f64::min),
        e.iter().cloned().fold(f64::NEG_INFINITY, f64::max),
    )
}

fn sub(k: &DMatrix<f64>, rows: &[usize], cols: &[usize]) -> DMatrix<f64> {
    DMatrix::from_fn(rows.len(), cols.len(), |r, c| k[(rows[r], cols[c])])
}

impl PanelStiffness {
    /// Validate a matrix in canonical order (N/m) for `layout`, with the DOF names as written
    /// in the file.
    pub fn new(
        k: DMatrix<f64>,
        names: Vec<String>,
        layout: Layout,
    ) -> Result<(PanelStiffness, Vec<StiffnessWarning>), StiffnessError> {
        if !(1..=MAX_ROLLERS).contains(&layout.rollers) {
            return Err(StiffnessError::Layout(format!(
                "a mechanism has 1 to {MAX_ROLLERS} rollers, got {}",
                layout.rollers
            )));
        }
        if !(1..=MAX_ACTUATORS).contains(&layout.actuators) {
            return Err(StiffnessError::Layout(format!(
                "a mechanism has 1 to {MAX_ACTUATORS} actuators, got {}",
                layout.actuators
            )));
        }
        let n = layout.dofs();
        if k.nrows() != n || k.ncols() != n || names.len() != n {
            return Err(StiffnessError::Layout(format!(
                "the matrix is {} x {} with {} names, the layout needs {n} DOFs",
                k.nrows(),
                k.ncols(),
                names.len()
            )));
        }
        for r in 0..n {
            for c in 0..n {
                if !k[(r, c)].is_finite() {
                    return Err(StiffnessError::NotFinite { row: r, col: c });
                }
            }
        }
        let max_abs = k.iter().fold(0.0f64, |m, x| m.max(x.abs()));
        if max_abs == 0.0 {
            return Err(StiffnessError::Zero);
        }
        let mut sym_err = 0.0f64;
        for r in 0..n {
            for c in (r + 1)..n {
                let d = (k[(r, c)] - k[(c, r)]).abs();
                if d > SYMMETRY_TOLERANCE * max_abs {
                    return Err(StiffnessError::NotSymmetric {
                        row: r,
                        col: c,
                        a: k[(r, c)],
                        b: k[(c, r)],
                        rel: d / max_abs,
                        tol: SYMMETRY_TOLERANCE,
                    });
                }
                sym_err = sym_err.max(d);
            }
        }
        let k = (&k + k.transpose()) * 0.5;
        let (min_eig, max_eig) = eig_min_max(&k);
        if min_eig < -NEGATIVE_EIGEN_TOLERANCE * max_eig {
            return Err(StiffnessError::Indefinite {
                value: min_eig,
                rel: -min_eig / max_eig,
                tol: NEGATIVE_EIGEN_TOLERANCE,
            });
        }
        let free = layout.free();
        let kff = sub(&k, &free, &free);
        let fe = SymmetricEigen::new(kff.clone());
        let (imin, kuu_min) = fe.eigenvalues.iter().cloned().enumerate().fold(
            (0, f64::INFINITY),
            |(bi, bv), (i, v)| if v < bv { (i, v) } else { (bi, bv) },
        );
        let kuu_max = fe
            .eigenvalues
            .iter()
            .cloned()
            .fold(f64::NEG_INFINITY, f64::max);
        if kuu_min <= 1e-12 * max_eig {
            let v = fe.eigenvectors.column(imin);
            let vmax = v.iter().fold(0.0f64, |m, x| m.max(x.abs()));
            let dofs = free
                .iter()
                .zip(v.iter())
                .filter(|(_, x)| x.abs() >= 0.1 * vmax)
                .map(|(i, _)| names[*i].clone())
                .collect();
            return Err(StiffnessError::SingularFree {
                min_eig: kuu_min,
                dofs,
            });
        }
        // The extras condensed out once: K_rr - K_re K_ee^-1 K_er over the attachment DOFs.
        let att: Vec<usize> = (0..layout.attached()).collect();
        let mut reduced = sub(&k, &att, &att);
        if layout.extras > 0 {
            let ext: Vec<usize> = (layout.attached()..n).collect();
            let kee = sub(&k, &ext, &ext);
            let kre = sub(&k, &att, &ext);
            let chol =
                nalgebra::Cholesky::new(kee).ok_or_else(|| StiffnessError::SingularFree {
                    min_eig: kuu_min,
                    dofs: ext.iter().map(|i| names[*i].clone()).collect(),
                })?;
            let x = chol.solve(&kre.transpose());
            reduced -= &kre * x;
            reduced = (&reduced + reduced.transpose()) * 0.5;
        }
        let nr = layout.rollers;
        let kww = reduced.view((nr, nr), (nr, nr)).into_owned();
        let kww_eig = SymmetricEigen::new(kww).eigenvalues;
        let kww_max = kww_eig.iter().cloned().fold(0.0f64, f64::max);
        let kww_rank = kww_eig.iter().filter(|e| **e > 1e-9 * kww_max).count();

        let na = layout.attached();
        let mut along = DVector::<f64>::zeros(na);
        let mut normal = DVector::<f64>::zeros(na);
        for i in 0..nr {
            along[layout.along(i)] = 1.0;
            normal[layout.normal(i)] = 1.0;
        }
        for a in 0..layout.actuators {
            along[layout.actuator(a)] = 1.0;
        }
        let ra = &reduced * along;
        let rn = &reduced * normal;
        let (along_dof, along_res) = ra.iter().enumerate().fold((0, 0.0f64), |(bi, bv), (i, v)| {
            if v.abs() > bv { (i, v.abs()) } else { (bi, bv) }
        });
        let normal_res = rn.iter().fold(0.0f64, |m, v| m.max(v.abs()));
        let diagnostics = StiffnessDiagnostics {
            max_abs_entry_n_per_m: max_abs,
            symmetry_error_n_per_m: sym_err,
            along_track_residual_n: along_res,
            along_track_residual_dof: along_dof,
            normal_residual_n: normal_res,
            min_eigenvalue_n_per_m: min_eig,
            max_eigenvalue_n_per_m: max_eig,
            kuu_condition: kuu_max / kuu_min,
            kww_rank,
        };
        let mut warnings = Vec::new();
        if sym_err > 0.0 {
            warnings.push(StiffnessWarning {
                message: format!(
                    "matrix is symmetric only to {:.3e} N/m ({:.2e} of the largest entry); it was \
                     symmetrised",
                    sym_err,
                    sym_err / max_abs
                ),
                // Larger asymmetries are refused above: what is left is a printed table's.
                rounding: true,
            });
        }
        if along_res > 1e-9 * max_abs {
            let rel = along_res / max_abs;
            let judged = if rel <= ROUNDING_RESIDUAL {
                "a size a table rounded to about six digits leaves; it shows as a small force \
                 with aligned tracks"
            } else {
                "too large for rounding (an exact stiffness's rows sum to zero): check the \
                 matrix's units and which DOFs are along the tracks"
            };
            warnings.push(StiffnessWarning {
                message: format!(
                    "rigid-body residual: K times a 1 m rigid along-track translation leaves {:.4} N \
                     on {} ({:.2e} of the largest entry), {judged}",
                    along_res, names[along_dof], rel
                ),
                rounding: rel <= ROUNDING_RESIDUAL,
            });
        }
        if normal_res > 1e-9 * max_abs {
            let rel = normal_res / max_abs;
            let judged = if rel <= ROUNDING_RESIDUAL {
                "a size a table rounded to about six digits leaves"
            } else {
                "too large for rounding: check the matrix's units and which DOFs are normal to \
                 the tracks"
            };
            warnings.push(StiffnessWarning {
                message: format!(
                    "rigid-body residual: K times a 1 m rigid normal translation leaves \
                     {normal_res:.4} N ({rel:.2e} of the largest entry), {judged}"
                ),
                rounding: rel <= ROUNDING_RESIDUAL,
            });
        }
        if min_eig < 0.0 {
            let rel = -min_eig / max_eig;
            let judged = if rel <= ROUNDING_RESIDUAL {
                "within the rounding of a printed matrix"
            } else {
                "more than rounding explains: check the matrix"
            };
            warnings.push(StiffnessWarning {
                message: format!(
                    "smallest eigenvalue is {min_eig:.4e} N/m ({rel:.2e} of the largest): slightly \
                     indefinite, {judged}"
                ),
                rounding: rel <= ROUNDING_RESIDUAL,
            });
        }
        if kuu_max / kuu_min > KUU_CONDITION_WARNING {
            warnings.push(StiffnessWarning {
                message: format!(
                    "the free block (along-track DOFs and extras) is ill-conditioned (condition number {:.3e})",
                    kuu_max / kuu_min
                ),
                rounding: false,
            });
        }
        Ok((
            PanelStiffness {
                k,
                names,
                layout,
                reduced,
                diagnostics,
            },
            warnings,
        ))
    }

    /// The symmetric matrix in canonical order, N/m (extras included).
    pub fn matrix(&self) -> &DMatrix<f64> {
        &self.k
    }

    /// The matrix over the attachment DOFs (`2N + M`, canonical order) with the extras
    /// condensed out, N/m: what the solver works on.
    pub fn reduced(&self) -> &DMatrix<f64> {
        &self.reduced
    }

    /// DOF names as written in the file, in canonical order.
    pub fn names(&self) -> &[String] {
        &self.names
    }

    /// The DOF roles.
    pub fn layout(&self) -> Layout {
        self.layout
    }

    /// The load-time figures of this matrix.
    pub fn diagnostics(&self) -> &StiffnessDiagnostics {
        &self.diagnostics
    }
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;

    /// The paper's Table 1 in kN/m, rows/columns v1 v2 v3 v4 w1 w2 w3 w4 v7 v8.
    pub(crate) const TABLE1_KN_PER_M: [[f64; 10]; 10] = [
        [
            62925.2, 599.5, 616.3, -47041.4, 0.7, -0.7, 0.7, -0.7, -20152.3, 3052.6,
        ],
        [
            599.5, 62923.7, -47043.5, 616.4, 0.2, -0.2, 0.2, -0.2, 3050.3, -20146.4,
        ],
        [
            616.3, -47043.5, 60353.1, 559.3, 0.5, -0.5, 0.5, -0.5, 1310.1, -15795.3,
        ],
        [
            -47041.4, 616.4, 559.3, 60349.9, 0.3, -0.3, 0.3, -0.3, -15793.0, 1308.8,
        ],
        [0.7, 0.2, 0.5, 0.3, 297.6, -297.6, 297.6, -297.6, -0.8, -0.9],
        [
            -0.7, -0.2, -0.5, -0.3, -297.6, 297.6, -297.6, 297.6, 0.8, 0.9,
        ],
        [0.7, 0.2, 0.5, 0.3, 297.6, -297.6, 297.6, -297.6, -0.8, -0.9],
        [
            -0.7, -0.2, -0.5, -0.3, -297.6, 297.6, -297.6, 297.6, 0.8, 0.9,
        ],
        [
            -20152.3, 3050.3, 1310.1, -15793.0, -0.8, 0.8, -0.8, 0.8, 54160.2, -22575.3,
        ],
        [
            3052.6, -20146.4, -15795.3, 1308.8, -0.9, 0.9, -0.9, 0.9, -22575.3, 54155.6,
        ],
    ];

    pub(crate) fn table1() -> Matrix10 {
        Matrix10::from_fn(|r, c| TABLE1_KN_PER_M[r][c] * 1e3)
    }

    pub(crate) fn names() -> Vec<String> {
        ["v1", "v2", "v3", "v4", "w1", "w2", "w3", "w4", "v7", "v8"]
            .map(String::from)
            .to_vec()
    }

    fn dm(k: Matrix10) -> DMatrix<f64> {
        DMatrix::from_fn(N_DOF, N_DOF, |r, c| k[(r, c)])
    }

    fn new10(k: Matrix10) -> Result<(PanelStiffness, Vec<StiffnessWarning>), StiffnessError> {
        PanelStiffness::new(dm(k), names(), Layout::PAPER)
    }

    /// The paper's Table 1 as a validated stiffness.
    pub(crate) fn table1_stiffness() -> PanelStiffness {
        new10(table1()).unwrap().0
    }

    #[test]
    fn table1_is_accepted_with_its_rounding_reported() {
        let (k, warnings) = new10(table1()).unwrap();
        let d = k.diagnostics();
        // Row v1 of Table 1 sums to -0.1 kN/m (its along-track translation residual).
        assert!((d.along_track_residual_n - 100.0).abs() < 1e-6, "{d:?}");
        assert_eq!(d.along_track_residual_dof, 0);
        assert_eq!(d.symmetry_error_n_per_m, 0.0);
        assert_eq!(d.kww_rank, 1);
        // numpy.linalg.eigvalsh(Table 1): smallest -1.6667e-2 kN/m, largest 1.09632e5 kN/m.
        assert!((d.min_eigenvalue_n_per_m + 16.667).abs() < 0.01, "{d:?}");
        assert!((d.max_eigenvalue_n_per_m - 1.09632e8).abs() < 1e4, "{d:?}");
        // numpy.linalg.cond(Kuu) = 8.1248
        assert!((d.kuu_condition - 8.1248).abs() < 1e-3, "{d:?}");
        assert!(
            warnings
                .iter()
                .any(|w| w.message.contains("rigid-body residual"))
        );
        assert!(warnings.iter().any(|w| w.message.contains("indefinite")));
    }

    #[test]
    fn a_residual_is_called_rounding_only_at_the_size_of_rounding() {
        let (_, w) = new10(table1()).unwrap();
        let m = &w
            .iter()
            .find(|w| w.message.contains("rigid-body residual"))
            .unwrap()
            .message;
        assert!(m.contains("rounded to about six digits"), "{m}");
        assert!(
            w.iter().all(|w| w.rounding),
            "Table 1's figures are its rounding: {w:?}"
        );
        // 1000 kN/m more on v1's diagonal: 1.6 % of the largest entry, no rounding.
        let mut k = table1();
        k[(0, 0)] += 1e6;
        let (_, w) = new10(k).unwrap();
        let m = &w
            .iter()
            .find(|w| w.message.contains("rigid-body residual"))
            .unwrap()
            .message;
        assert!(m.contains("too large for rounding"), "{m}");
        assert!(
            !w.iter()
                .find(|w| w.message.contains("rigid-body residual"))
                .unwrap()
                .rounding
        );
    }

    #[test]
    fn bad_matrices_are_rejected_each_with_its_own_error() {
        let mut k = table1();
        k[(0, 9)] += 1.0e3;
        assert!(matches!(
            new10(k),
            Err(StiffnessError::NotSymmetric { row: 0, col: 9, .. })
        ));
        let mut k = table1();
        k[(3, 3)] = f64::NAN;
        assert!(matches!(
            new10(k),
            Err(StiffnessError::NotFinite { row: 3, col: 3 })
        ));
        let mut k = table1();
        k[(4, 4)] = -297.6e3;
        assert!(matches!(new10(k), Err(StiffnessError::Indefinite { .. })));
        let mut k = table1();
        for i in 0..4 {
            for j in 0..10 {
                k[(i, j)] = 0.0;
                k[(j, i)] = 0.0;
            }
        }
        assert!(matches!(new10(k), Err(StiffnessError::SingularFree { .. })));
        assert!(matches!(
            new10(Matrix10::zeros()),
            Err(StiffnessError::Zero)
        ));
    }

    #[test]
    fn extras_are_condensed_out_exactly_and_a_free_mode_is_named() {
        // Table 1 with one extra DOF x tied to w1 by a spring of 1000 kN/m: condensing x out
        // adds the series spring k_s k_x / (k_s + k_x) on w1 (k_x its ground spring).
        let (ks, kx) = (1e6, 3e6);
        let mut k = DMatrix::zeros(11, 11);
        let t = table1();
        for r in 0..10 {
            for c in 0..10 {
                k[(r, c)] = t[(r, c)];
            }
        }
        k[(4, 4)] += ks;
        k[(4, 10)] = -ks;
        k[(10, 4)] = -ks;
        k[(10, 10)] = ks + kx;
        let mut names = names();
        names.push("x".into());
        let layout = Layout {
            extras: 1,
            ..Layout::PAPER
        };
        let (p, _) = PanelStiffness::new(k.clone(), names.clone(), layout).unwrap();
        assert_eq!(p.reduced().nrows(), 10);
        let series = ks * kx / (ks + kx);
        let mut expect = dm(t);
        expect[(4, 4)] += series;
        assert!((p.reduced() - expect).amax() < 1e-6, "{}", p.reduced());
        // Without its ground spring x floats with w1 held: a zero-stiffness mode of the free
        // block that moves x alone.
        k[(10, 10)] = ks;
        k[(4, 4)] = t[(4, 4)] + ks;
        let mut loose = k.clone();
        loose[(4, 10)] = 0.0;
        loose[(10, 4)] = 0.0;
        loose[(10, 10)] = 0.0;
        loose[(4, 4)] = t[(4, 4)];
        match PanelStiffness::new(loose, names, layout) {
            Err(e @ StiffnessError::SingularFree { .. }) => {
                let StiffnessError::SingularFree { dofs, .. } = &e else {
                    unreachable!()
                };
                assert_eq!(dofs, &["x".to_string()]);
                assert!(e.to_string().contains("moves x with no stiffness"), "{e}");
            }
            other => panic!("{other:?}"),
        }
    }

    #[test]
    fn layouts_outside_the_limits_are_refused() {
        let k = DMatrix::identity(3, 3);
        let names: Vec<String> = ["a", "b", "c"].map(String::from).to_vec();
        let bad = Layout {
            rollers: 1,
            actuators: 0,
            extras: 1,
        };
        assert!(matches!(
            PanelStiffness::new(k.clone(), names.clone(), bad),
            Err(StiffnessError::Layout(m)) if m.contains("1 to 4 actuators")
        ));
        let one = Layout {
            rollers: 1,
            actuators: 1,
            extras: 0,
        };
        assert!(PanelStiffness::new(k, names, one).is_ok());
    }
}
