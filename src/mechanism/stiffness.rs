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

/// Relative asymmetry (of the largest entry) above which a matrix is rejected.
pub const SYMMETRY_TOLERANCE: f64 = 1e-6;
/// Relative negative eigenvalue (of the largest) above which a matrix is rejected.
pub const NEGATIVE_EIGEN_TOLERANCE: f64 = 1e-6;
/// Residual (of the largest entry) up to which a rigid-body residual or a negative eigenvalue
/// is called the rounding of a printed matrix (six significant digits leave about 1e-6).
pub const ROUNDING_RESIDUAL: f64 = 1e-5;
/// Condition number of the free block above which a warning is given.
pub const KUU_CONDITION_WARNING: f64 = 1e8;
/// Largest stiffness entry accepted, N/m: a steel bar 1 m^2 in section and 0.2 mm long. A
/// larger entry is a unit mistake or a penalty spring (which ruins the condensation's
/// accuracy), and entries near the top of the double range would overflow in the sums.
pub const MAX_PLAUSIBLE_N_PER_M: f64 = 1e15;
/// Round-off of floating point on every entry, as a fraction of the largest entry: what an FE
/// reduction and the condensation here leave on an exact matrix. Added to the rounding of the
/// entries as written when modes are called zero.
pub const FLOAT_ROUNDING: f64 = 1e-12;
/// Most DOFs a stiffness matrix may have. The matrix is held dense and the extras are
/// condensed out by a dense Cholesky factorisation, whose memory grows as the square and time
/// as the cube of the DOF count.
pub const MAX_MATRIX_DOFS: usize = 3000;
/// Why [`MAX_MATRIX_DOFS`] exists, for messages.
pub const MAX_DOFS_WHY: &str = "the matrix is held dense and its extra DOFs are condensed out \
     by a dense factorisation (memory grows as the square of the DOF count, time as the cube); \
     reduce the FE model to the attachment DOFs (and the few fittings that matter) before \
     exporting it, e.g. Nastran's ASET with EXTSEOUT";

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
        rollers: 4,
        actuators: 2,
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
    /// An entry is larger than any structure's stiffness.
    #[error(
        "{value:.4e} N/m is beyond any structure's stiffness (at most {MAX_PLAUSIBLE_N_PER_M:.0e} \
         N/m: a steel bar 1 m^2 in section and 0.2 mm long has 1e15 N/m); check the matrix's \
         unit, and model a rigid support by holding the DOF in the FE model, not by a penalty \
         spring"
    )]
    Implausible {
        /// Row (canonical index).
        row: usize,
        /// Column (canonical index).
        col: usize,
        /// The entry, N/m.
        value: f64,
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
    #[error(
        "matrix is zero: no motion of the retained DOFs deforms the panel. A statically \
         determinate support gives that (one roller per track on a two-track slat: every \
         combination of the retained DOFs is a rigid-body motion), and it cannot be solved \
         here: with the roller normals and the actuators held, the rollers could still slide \
         along their tracks with no force. Give two rollers per track, or a third track, so \
         that the rollers' relative motion deforms the panel"
    )]
    Zero,
    /// A DOF whose row and column are zero: the matrix gives it no stiffness at all.
    #[error(
        "DOF {name} has no stiffness: its row and column are zero, so nothing in the matrix \
         couples it to the panel (a column or a component missing from the file?); every DOF \
         with a role must be resisted by the panel"
    )]
    NoStiffness {
        /// Canonical index of the DOF.
        dof: usize,
        /// Its name.
        name: String,
    },
    /// A diagonal entry that is negative, or zero with a non-zero row.
    #[error(
        "matrix is not positive semi-definite at DOF {name}: its diagonal entry is {value:.4e} \
         N/m{coupled}; a stiffness matrix stores energy, so every diagonal entry is positive \
         (zero only for a DOF with a zero row)"
    )]
    BadDiagonal {
        /// Canonical index of the DOF.
        dof: usize,
        /// Its name.
        name: String,
        /// The diagonal entry, N/m.
        value: f64,
        /// For a zero diagonal, the DOF it is nevertheless coupled to.
        coupled: String,
    },
    /// The matrix has a clearly negative eigenvalue: it would create energy.
    #[error(
        "matrix is not positive semi-definite: eigenvalue {value:.4e} N/m is {rel:.3e} of the \
         largest (tolerance {tol:.0e}); a stiffness matrix stores energy, it never releases \
         it{hint}"
    )]
    Indefinite {
        /// The most negative eigenvalue, N/m.
        value: f64,
        /// Its size relative to the largest eigenvalue.
        rel: f64,
        /// Tolerance used.
        tol: f64,
        /// What a matrix of this kind usually is, when the figures say something.
        hint: String,
    },
    /// A mode of the free DOFs (roller along-track DOFs and extras) whose stiffness is zero to
    /// within the matrix's rounding, with the roller normals and the actuators held.
    #[error(
        "the panel is a mechanism: with the roller normals and the actuators held, a mode that \
         moves {} has a stiffness of {min_eig:.3e} N/m, zero to within the rounding of the \
         matrix's entries ({bound:.3e} N/m); {cause}",
        dofs.join(", ")
    )]
    SingularFree {
        /// The mode's stiffness (its Rayleigh quotient), N/m.
        min_eig: f64,
        /// What the rounding of the entries can make of it, N/m.
        bound: f64,
        /// DOF names that the zero-stiffness mode moves.
        dofs: Vec<String>,
        /// The likely cause, in words.
        cause: String,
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
    /// Smallest eigenvalue of the matrix over the attachment DOFs (extras condensed out), N/m
    /// (slightly negative for a rounded table).
    pub min_eigenvalue_n_per_m: f64,
    /// Largest eigenvalue of the matrix over the attachment DOFs, N/m.
    pub max_eigenvalue_n_per_m: f64,
    /// Condition number of the along-track block (extras condensed out) that the solver's
    /// static condensation inverts.
    pub kuu_condition: f64,
    /// Numerical rank of the roller-normal block Kww after the extras are condensed out (1 for
    /// a panel whose only normal energy is twist, as the paper's Table 1).
    pub kww_rank: usize,
    /// Largest |S_ww| entry, N/m: the roller-normal block of the stiffness condensed to the
    /// roller normals and the actuators (along-track DOFs and extras free), what a roller's
    /// misalignment works against.
    pub sww_max_n_per_m: f64,
    /// What the rounding of the entries can make of `sww_max_n_per_m`, N/m.
    pub sww_rounding_n_per_m: f64,
    /// `S_ww` is zero to within that rounding: the layout is statically determinate.
    pub statically_determinate: bool,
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

/// A figure that is suspicious but not fatal, or a fact about the input such as the rounding
/// residual of a published table.
#[derive(Debug, Clone, PartialEq)]
pub struct StiffnessWarning {
    /// What the warning is about, in words, with the figure.
    pub message: String,
    /// A fact about the input, nothing to act on: a figure within the rounding of a printed
    /// matrix (at most [`ROUNDING_RESIDUAL`] of the largest entry, or symmetrised within
    /// [`SYMMETRY_TOLERANCE`]), or a statically determinate layout.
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

/// `|a|^T R |b|`: what entry-wise errors of at most `R` can make of `a^T K b`.
fn spread(r: &DMatrix<f64>, a: &DVector<f64>, b: &DVector<f64>) -> f64 {
    let ra = r * b.abs();
    a.abs().dot(&ra)
}

/// Inverse iteration with a Cholesky factor: the smallest eigenvalue of a symmetric positive
/// definite matrix and its unit eigenvector (a fixed start vector, so the result is the same on
/// every run).
fn smallest_eigenpair(
    m: &DMatrix<f64>,
    chol: &nalgebra::Cholesky<f64, nalgebra::Dyn>,
) -> (f64, DVector<f64>) {
    let n = m.nrows();
    let mut v = DVector::from_fn(n, |i, _| 1.0 + ((i * 7919) % 101) as f64 / 101.0);
    v /= v.norm();
    let mut lambda = f64::INFINITY;
    for _ in 0..200 {
        let mut w = chol.solve(&v);
        let norm = w.norm();
        if !(norm.is_finite() && norm > 0.0) {
            break;
        }
        w /= norm;
        let next = w.dot(&(m * &w));
        let done = (lambda - next).abs() <= 1e-12 * next.abs();
        lambda = next;
        v = w;
        if done {
            break;
        }
    }
    (lambda, v)
}

/// The likely cause of a zero-stiffness mode of the free DOFs, from the DOFs it moves.
fn mechanism_cause(layout: &Layout, mode: &DVector<f64>, names: &[String]) -> String {
    let vmax = mode.amax();
    let moves = |i: usize| mode[i].abs() >= 0.1 * vmax;
    let extras: Vec<&str> = (layout.attached()..layout.dofs())
        .filter(|&i| moves(i))
        .map(|i| names[i].as_str())
        .collect();
    if !extras.is_empty() {
        return format!(
            "it moves {}, which no role names: if one of them is an actuator, name it in \
             `actuators` (an actuator left out is free, and the panel slides along its tracks); \
             if the panel is supported there, the model is missing that support",
            extras.join(", ")
        );
    }
    let along: Vec<f64> = (0..layout.rollers).map(|i| mode[layout.along(i)]).collect();
    let first = along[0];
    if along.iter().all(|a| (a - first).abs() <= 0.1 * first.abs()) {
        return "it moves the rollers along their tracks together, which the actuators do not \
                hold: rollers on one line let the panel turn about that line as its axles slide \
                (place a roller, or a second roller of a track, off the line, or a third track), \
                or the actuator DOFs are not along the deployment direction"
            .to_string();
    }
    "the rollers slide along their tracks by different amounts with the actuators held: rollers \
     on one line let the panel turn about that line (place a roller, or a second roller of a \
     track, off the line, or a third track), or the actuators do not restrain this motion"
        .to_string()
}

impl PanelStiffness {
    /// Validate a matrix in canonical order (N/m) for `layout`, with the DOF names as written
    /// in the file, taking its entries as exact (round-off of floating point only).
    pub fn new(
        k: DMatrix<f64>,
        names: Vec<String>,
        layout: Layout,
    ) -> Result<(PanelStiffness, Vec<StiffnessWarning>), StiffnessError> {
        PanelStiffness::with_rounding(k, names, layout, None)
    }

    /// Validate a matrix as [`PanelStiffness::new`], with `rounding` the largest error of each
    /// entry as written (half a unit of its last written digit, N/m, canonical order): the
    /// bound against which a mode of the free DOFs is called zero (a mechanism) and the
    /// roller-normal block zero (a statically determinate layout). To it is added
    /// [`FLOAT_ROUNDING`] of the largest entry on every entry, the round-off of an FE
    /// reduction and of the condensation here.
    pub fn with_rounding(
        k: DMatrix<f64>,
        names: Vec<String>,
        layout: Layout,
        rounding: Option<&DMatrix<f64>>,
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
        if n > MAX_MATRIX_DOFS {
            return Err(StiffnessError::Layout(format!(
                "the matrix has {n} DOFs; at most {MAX_MATRIX_DOFS} are read: {MAX_DOFS_WHY}"
            )));
        }
        if k.nrows() != n || k.ncols() != n || names.len() != n {
            return Err(StiffnessError::Layout(format!(
                "the matrix is {} x {} with {} names, the layout needs {n} DOFs",
                k.nrows(),
                k.ncols(),
                names.len()
            )));
        }
        if let Some(r) = rounding
            && (r.nrows() != n || r.ncols() != n)
        {
            return Err(StiffnessError::Layout(format!(
                "the rounding is {} x {}, the matrix {n} x {n}",
                r.nrows(),
                r.ncols()
            )));
        }
        for c in 0..n {
            for r in 0..n {
                if !k[(r, c)].is_finite() {
                    return Err(StiffnessError::NotFinite { row: r, col: c });
                }
            }
        }
        for c in 0..n {
            for r in 0..n {
                if k[(r, c)].abs() > MAX_PLAUSIBLE_N_PER_M {
                    return Err(StiffnessError::Implausible {
                        row: r,
                        col: c,
                        value: k[(r, c)],
                    });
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
        // Halved before adding: entries are bounded above, but the sum of two near the top of
        // the double range would not be.
        let k = &k * 0.5 + k.transpose() * 0.5;
        for i in 0..n {
            let d = k[(i, i)];
            if d > 0.0 {
                continue;
            }
            let coupled = (0..n).find(|&j| k[(i, j)] != 0.0);
            match (d < 0.0, coupled) {
                (false, None) => {
                    return Err(StiffnessError::NoStiffness {
                        dof: i,
                        name: names[i].clone(),
                    });
                }
                (negative, coupled) => {
                    return Err(StiffnessError::BadDiagonal {
                        dof: i,
                        name: names[i].clone(),
                        value: d,
                        coupled: match (negative, coupled) {
                            (false, Some(j)) => format!(
                                " but it is coupled to {} ({:.4e} N/m): a diagonal entry missing \
                                 from the file?",
                                names[j],
                                k[(i, j)]
                            ),
                            _ => String::new(),
                        },
                    });
                }
            }
        }
        // Entry-wise error bound: the source's rounding plus floating-point round-off.
        let float = FLOAT_ROUNDING * max_abs;
        let rnd = match rounding {
            Some(r) => r.map(|x| x.abs() + float),
            None => DMatrix::from_element(n, n, float),
        };

        // The extras condensed out once: K_rr - K_re K_ee^-1 K_er over the attachment DOFs.
        let na = layout.attached();
        let att: Vec<usize> = (0..na).collect();
        let ext: Vec<usize> = (na..n).collect();
        let mut reduced = sub(&k, &att, &att);
        // The extras' response to a unit motion of each attachment DOF (n_e x na).
        let mut x_ext = DMatrix::<f64>::zeros(ext.len(), na);
        if layout.extras > 0 {
            let kee = sub(&k, &ext, &ext);
            let kre = sub(&k, &att, &ext);
            let Some(chol) = nalgebra::Cholesky::new(kee.clone()) else {
                return Err(Self::extras_mechanism(&kee, &layout, &names, &rnd));
            };
            let (mu, v) = smallest_eigenpair(&kee, &chol);
            let mut full = DVector::zeros(n);
            for (e, x) in ext.iter().zip(v.iter()) {
                full[*e] = *x;
            }
            let bound = spread(&rnd, &full, &full);
            if mu.is_nan() || mu <= bound {
                return Err(StiffnessError::SingularFree {
                    min_eig: mu,
                    bound,
                    dofs: Self::moved(&full, &names),
                    cause: mechanism_cause(&layout, &full, &names),
                });
            }
            x_ext = -chol.solve(&kre.transpose());
            reduced += &kre * &x_ext;
            reduced = &reduced * 0.5 + reduced.transpose() * 0.5;
        }
        // A vector over the attachment DOFs extended to all DOFs by the extras' response.
        let extend = |a: &DVector<f64>| -> DVector<f64> {
            let mut full = DVector::zeros(n);
            full.rows_mut(0, na).copy_from(a);
            if layout.extras > 0 {
                let e = &x_ext * a;
                full.rows_mut(na, layout.extras).copy_from(&e);
            }
            full
        };
        if reduced.iter().any(|x| !x.is_finite()) {
            return Err(StiffnessError::Layout(
                "condensing the extra DOFs out gave a number that is not finite: the extras' \
                 block is too close to singular"
                    .to_string(),
            ));
        }
        let (min_eig, max_eig) = eig_min_max(&reduced);
        if !(min_eig.is_finite() && max_eig.is_finite()) {
            return Err(StiffnessError::Layout(format!(
                "the eigenvalues of the matrix are not finite numbers ({min_eig}, {max_eig})"
            )));
        }
        if min_eig < -NEGATIVE_EIGEN_TOLERANCE * max_eig || max_eig <= 0.0 {
            let rel = if max_eig > 0.0 {
                -min_eig / max_eig
            } else {
                f64::INFINITY
            };
            let hint = if rel >= 1e-2 {
                "; eigenvalues of both signs and of like size are what the round-off of a zero \
                 matrix looks like: a statically determinate support (one roller per track on a \
                 two-track slat) condenses to zero, and cannot be solved here; give two rollers \
                 per track, or a third track"
                    .to_string()
            } else {
                String::new()
            };
            return Err(StiffnessError::Indefinite {
                value: min_eig,
                rel,
                tol: NEGATIVE_EIGEN_TOLERANCE,
                hint,
            });
        }
        // The free block of the solver: the along-track DOFs, extras condensed out. Each of its
        // modes is checked against what the rounding can make of its stiffness.
        let nr = layout.rollers;
        let kaa = reduced.view((0, 0), (nr, nr)).into_owned();
        let ae = SymmetricEigen::new(kaa.clone());
        let mut order: Vec<usize> = (0..nr).collect();
        order.sort_by(|a, b| ae.eigenvalues[*a].total_cmp(&ae.eigenvalues[*b]));
        for &m in &order {
            let mut a = DVector::zeros(na);
            a.rows_mut(0, nr).copy_from(&ae.eigenvectors.column(m));
            let full = extend(&a);
            let bound = spread(&rnd, &full, &full);
            let lambda = ae.eigenvalues[m];
            if lambda.is_nan() || lambda <= bound {
                return Err(StiffnessError::SingularFree {
                    min_eig: lambda,
                    bound,
                    dofs: Self::moved(&full, &names),
                    cause: mechanism_cause(&layout, &full, &names),
                });
            }
        }
        let kuu_min = ae.eigenvalues[order[0]];
        let kuu_max = ae.eigenvalues[order[nr - 1]];

        // S = the stiffness over the roller normals and the actuators with the free DOFs
        // relaxed; its roller-normal block S_ww is what a roller's misalignment works against.
        let kaa_chol = nalgebra::Cholesky::new(kaa).ok_or_else(|| {
            StiffnessError::Layout(
                "the along-track block is not positive definite after the mode check".to_string(),
            )
        })?;
        let kap = reduced.view((0, nr), (nr, na - nr)).into_owned();
        let y = -kaa_chol.solve(&kap);
        let relaxed: Vec<DVector<f64>> = (0..nr)
            .map(|i| {
                let mut a = DVector::zeros(na);
                a[layout.normal(i)] = 1.0;
                for r in 0..nr {
                    a[r] = y[(r, i)];
                }
                extend(&a)
            })
            .collect();
        let mut sww_max = 0.0f64;
        let mut sww_rounding = 0.0f64;
        let mut determinate = true;
        let k_relaxed: Vec<DVector<f64>> = relaxed.iter().map(|v| &k * v).collect();
        let r_relaxed: Vec<DVector<f64>> = relaxed.iter().map(|v| &rnd * v.abs()).collect();
        for i in 0..nr {
            for j in 0..nr {
                let s = relaxed[i].dot(&k_relaxed[j]);
                let b = relaxed[i].abs().dot(&r_relaxed[j]);
                sww_max = sww_max.max(s.abs());
                sww_rounding = sww_rounding.max(b);
                if s.abs() > b {
                    determinate = false;
                }
            }
        }

        let kww = reduced.view((nr, nr), (nr, nr)).into_owned();
        let kww_eig = SymmetricEigen::new(kww).eigenvalues;
        let kww_max = kww_eig.iter().cloned().fold(0.0f64, f64::max);
        let kww_rank = kww_eig.iter().filter(|e| **e > 1e-9 * kww_max).count();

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
            sww_max_n_per_m: sww_max,
            sww_rounding_n_per_m: sww_rounding,
            statically_determinate: determinate,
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
                    "the free block (along-track DOFs, extras condensed out) is ill-conditioned \
                     (condition number {:.3e}), though no mode of it is zero to within the \
                     matrix's rounding",
                    kuu_max / kuu_min
                ),
                rounding: false,
            });
        }
        if determinate {
            warnings.push(StiffnessWarning {
                message: format!(
                    "statically determinate layout: with the actuators held and the rollers free \
                     along their tracks, the roller normals meet no stiffness (largest entry of \
                     that block {sww_max:.3e} N/m, within the {sww_rounding:.3e} N/m the \
                     matrix's rounding allows): a roller's misalignment or offset builds no \
                     force, and the loads reach the rollers and the actuators by equilibrium \
                     alone; two rollers on a track, or a further track, make misalignment work \
                     against the panel"
                ),
                rounding: true,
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

    /// The names of the DOFs a mode moves (at least a tenth of its largest component).
    fn moved(mode: &DVector<f64>, names: &[String]) -> Vec<String> {
        let vmax = mode.amax();
        (0..mode.len())
            .filter(|&i| mode[i].abs() >= 0.1 * vmax && vmax > 0.0)
            .map(|i| names[i].clone())
            .collect()
    }

    /// The error for an extras' block that is not positive definite: its smallest mode.
    fn extras_mechanism(
        kee: &DMatrix<f64>,
        layout: &Layout,
        names: &[String],
        rnd: &DMatrix<f64>,
    ) -> StiffnessError {
        let n = layout.dofs();
        let na = layout.attached();
        let e = SymmetricEigen::new(kee.clone());
        let (imin, mu) = e.eigenvalues.iter().cloned().enumerate().fold(
            (0, f64::INFINITY),
            |(bi, bv), (i, v)| if v < bv { (i, v) } else { (bi, bv) },
        );
        let mut full = DVector::zeros(n);
        for (r, x) in e.eigenvectors.column(imin).iter().enumerate() {
            full[na + r] = *x;
        }
        StiffnessError::SingularFree {
            min_eig: mu,
            bound: spread(rnd, &full, &full),
            dofs: Self::moved(&full, names),
            cause: mechanism_cause(layout, &full, names),
        }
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

    /// The roller normals meet no stiffness with the actuators held and the rollers free along
    /// their tracks (`S_ww` zero to within the matrix's rounding): a misalignment builds no
    /// force, the loads reach the supports by equilibrium alone.
    pub fn is_statically_determinate(&self) -> bool {
        self.diagnostics.statically_determinate
    }
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;
    /// The paper panel's attachment DOFs.
    const N_DOF: usize = 10;

    /// A 10 x 10 matrix in the paper's canonical DOF order.
    pub(crate) type Matrix10 = nalgebra::SMatrix<f64, N_DOF, N_DOF>;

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
        assert!(matches!(
            new10(k),
            Err(StiffnessError::BadDiagonal { dof: 4, .. })
        ));
        // A coupling larger than its two diagonals allow: v1 (6.29e7 N/m) and w1 (2.98e5 N/m)
        // coupled by 5e7 N/m has a 2 x 2 determinant below zero.
        let mut k = table1();
        k[(0, 4)] = 5e7;
        k[(4, 0)] = 5e7;
        assert!(matches!(new10(k), Err(StiffnessError::Indefinite { .. })));
        let mut k = table1();
        k[(4, 4)] = 0.0;
        let e = new10(k).unwrap_err();
        assert!(
            matches!(e, StiffnessError::BadDiagonal { dof: 4, .. }),
            "{e:?}"
        );
        assert!(e.to_string().contains("coupled to"), "{e}");
        let mut k = table1();
        for i in 0..4 {
            for j in 0..10 {
                k[(i, j)] = 0.0;
                k[(j, i)] = 0.0;
            }
        }
        assert!(matches!(
            new10(k),
            Err(StiffnessError::NoStiffness { dof: 0, .. })
        ));
        // Near the top of the double range: refused before any sum can overflow.
        for (r, c) in [(0, 0), (0, 9)] {
            let mut k = table1();
            k[(r, c)] = 1.0e308;
            k[(c, r)] = 1.0e308;
            let e = new10(k).unwrap_err();
            assert!(
                matches!(e, StiffnessError::Implausible { row, col, .. } if row.min(col) == r && row.max(col) == c),
                "{e:?}"
            );
        }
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
        match PanelStiffness::new(loose, names.clone(), layout) {
            Err(StiffnessError::NoStiffness { name, .. }) => assert_eq!(name, "x"),
            other => panic!("{other:?}"),
        }
        // Two extras x, y tied to each other only: together they float (a support missing).
        let mut k = DMatrix::zeros(12, 12);
        for r in 0..10 {
            for c in 0..10 {
                k[(r, c)] = t[(r, c)];
            }
        }
        k[(10, 10)] = ks;
        k[(11, 11)] = ks;
        k[(10, 11)] = -ks;
        k[(11, 10)] = -ks;
        let mut names2 = names;
        names2.push("y".into());
        let layout2 = Layout {
            extras: 2,
            ..Layout::PAPER
        };
        match PanelStiffness::new(k, names2, layout2) {
            Err(e @ StiffnessError::SingularFree { .. }) => {
                let StiffnessError::SingularFree { dofs, .. } = &e else {
                    unreachable!()
                };
                assert_eq!(dofs, &["x".to_string(), "y".to_string()]);
                let m = e.to_string();
                assert!(m.contains("the panel is a mechanism"), "{m}");
                assert!(m.contains("which no role names"), "{m}");
            }
            other => panic!("{other:?}"),
        }
    }

    /// A one-roller panel over (v, w, a): energy `c (v + w - a)^2 + d w^2 + e v^2`.
    fn one_roller(c: f64, d: f64, e: f64) -> DMatrix<f64> {
        let r = DVector::from_vec(vec![1.0, 1.0, -1.0]);
        let mut k = &r * r.transpose() * c;
        k[(1, 1)] += d;
        k[(0, 0)] += e;
        k
    }

    fn three() -> (Vec<String>, Layout) {
        (
            ["v", "w", "a"].map(String::from).to_vec(),
            Layout {
                rollers: 1,
                actuators: 1,
                extras: 0,
            },
        )
    }

    #[test]
    fn a_mode_is_zero_when_the_rounding_of_the_entries_can_explain_it() {
        // v coupled to nothing but a spring to ground of 1e-3 N/m, against 1e7 N/m elsewhere:
        // exact entries leave it a (very soft) spring, entries written to 0.05 N/m do not.
        let (names, layout) = three();
        let mut k = DMatrix::zeros(3, 3);
        k[(0, 0)] = 1e-3;
        k[(1, 1)] = 1e7;
        k[(2, 2)] = 1e7;
        assert!(PanelStiffness::new(k.clone(), names.clone(), layout).is_ok());
        let rounding = DMatrix::from_element(3, 3, 0.05);
        match PanelStiffness::with_rounding(k, names, layout, Some(&rounding)) {
            Err(e @ StiffnessError::SingularFree { .. }) => {
                let StiffnessError::SingularFree {
                    min_eig,
                    bound,
                    dofs,
                    ..
                } = &e
                else {
                    unreachable!()
                };
                // The mode is v alone: its stiffness 1e-3 N/m, its bound 0.05 N/m plus the
                // floating-point floor.
                assert!((min_eig - 1e-3).abs() < 1e-12, "{e}");
                assert!((bound - (0.05 + FLOAT_ROUNDING * 1e7)).abs() < 1e-12, "{e}");
                assert_eq!(dofs, &["v".to_string()]);
                assert!(e.to_string().contains("actuators do not hold"), "{e}");
            }
            other => panic!("{other:?}"),
        }
    }

    #[test]
    fn a_determinate_layout_is_said_to_be_one() {
        // c (v + w - a)^2: with a held and v free, w is taken up by v and meets no stiffness:
        // S_ww = c - c^2 / c = 0. A spring d on w alone makes S_ww = d.
        let (names, layout) = three();
        let (p, w) = PanelStiffness::new(one_roller(2e7, 0.0, 0.0), names.clone(), layout).unwrap();
        assert!(p.is_statically_determinate(), "{:?}", p.diagnostics());
        assert!(p.diagnostics().sww_max_n_per_m <= p.diagnostics().sww_rounding_n_per_m);
        let note = w
            .iter()
            .find(|w| w.message.contains("statically determinate layout"))
            .expect("a note");
        assert!(note.rounding);
        let d = 3e5;
        let (p, w) = PanelStiffness::new(one_roller(2e7, d, 0.0), names, layout).unwrap();
        assert!(!p.is_statically_determinate());
        assert!(
            (p.diagnostics().sww_max_n_per_m - d).abs() < 1e-6 * d,
            "{:?}",
            p.diagnostics()
        );
        assert!(
            !w.iter()
                .any(|w| w.message.contains("statically determinate"))
        );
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
