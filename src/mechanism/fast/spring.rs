//! The fast walk of the linear contact law (the shipped flap's): the same model and the same
//! active-set rule as the reference (`contact.rs`), arranged so that a contact state costs one
//! 4-wide triangular solve and a stroke step a few vector operations.
//!
//! A state is two 4-bit masks: the rollers pressing their lower face (`z < lo`) and their upper
//! face (`z > hi`); an interference roller presses both. Its system is `S_ww + eps I + k n_i`
//! on the diagonal (`n_i` faces pressed) with a constant right-hand side per roller, so the
//! roller positions are an affine map of the step's load coefficients `c = (s, A, N)`. Each
//! roller's diagonal takes one of two values, so a sample has 16 systems: their LDL^t factors
//! are computed once per sample, row by row for all of them in lanes (`Factors`), with the
//! explicit inverse `W` of each unit triangle. A candidate state is tested at the step's loads
//! through `W` (two rounds of independent 4-wide products, where the triangular solves are a
//! chain of six); the state that holds solves its whole map with its factors (the four
//! right-hand sides as one 4-wide solve), and the step's positions come from the map.
//! The state that holds keeps the map: the following steps evaluate it (three 4-wide products),
//! test the state (two comparisons), and evaluate the outputs from the positions through the
//! state's per-roller output columns. A state that holds over many steps folds those columns
//! through its map first (outputs directly affine in `c`, half the work a step).
//!
//! The reference's step-by-step solve and this walk agree to 1e-9 of the largest force (tests
//! in `solver.rs`); this walk is not bit-identical to it (it evaluates positions from the map,
//! where the reference solves each step). It is one walk for the summary and the history, and
//! generic over its lanes ([`Quad`]): the AVX2 build uses explicit AVX instructions, the
//! baseline the portable lanes, with the same IEEE operations in the same order.

use super::N_DOF;
use super::condense::{Chol4, sin_cos};
use super::walk::{Ldlt4, MAX_STATE_UPDATES, coefficients, empty_summary, step_result};
use crate::mechanism::sample::{EPS_REL, SampleInputs, SolveSummary, StepLoad, StepResult};

/// Per 4-bit mask, 1.0 for each set bit (roller `i` is bit `i`).
const BITS: [[f64; 4]; 16] = {
    let mut t = [[0.0; 4]; 16];
    let mut m = 0;
    while m < 16 {
        let mut i = 0;
        while i < 4 {
            if m & (1 << i) != 0 {
                t[m][i] = 1.0;
            }
            i += 1;
        }
        m += 1;
    }
    t
};

/// A state's first steps take its outputs from its columns; from the step after these, if at
/// least [`FOLD_MIN_LEFT`] steps are left there, from its columns folded through its map (the
/// fold costs about what eight folded steps save).
const UNFOLDED: usize = 2;
const FOLD_MIN_LEFT: usize = 6;

/// The walk for lanes `$q`, every function carrying the attributes `$attr` (the portable build
/// inlines everything into the solver; the AVX2 build compiles everything for AVX2).
macro_rules! spring_walk {
    ($q:ty, $(#[$attr:meta])*) => {
        use super::*;
        type Q = $q;

/// Outputs as two 4-lane halves: the roller reactions (w1..w4) and the actuator forces (lanes 0
/// and 1; lanes 2 and 3 stay zero), N.
#[derive(Debug, Clone, Copy)]
struct Out {
    r: Q,
    a: Q,
}

impl Out {
    $(#[$attr])*
    fn add(self, o: Out) -> Out {
        Out {
            r: self.r.add(o.r),
            a: self.a.add(o.a),
        }
    }

    $(#[$attr])*
    fn sub(self, o: Out) -> Out {
        Out {
            r: self.r.sub(o.r),
            a: self.a.sub(o.a),
        }
    }

    $(#[$attr])*
    fn scale(self, x: Q) -> Out {
        Out {
            r: self.r.mul(x),
            a: self.a.mul(x),
        }
    }
}

/// The condensed sample (`condense.rs`, the same arithmetic per entry) in lanes: the rows of
/// `S` over (w1..w4) as numbers (the factorisations read them), the `S_wa` rows (the actuator
/// columns of each roller's row; lanes 2 and 3 zero), `S_aa` row-major, and the rows of
/// `X = Kuu^-1 Kup`, scaled by the stiffness scale except `X`.
struct Cond {
    sww: [[f64; 4]; 4],
    swa: [Q; 4],
    saa: [f64; 4],
    g: [Out; 4],
    /// `cos(theta_j)`, `sin(theta_j)` of each track's misalignment (the aerodynamic load is
    /// resolved into the turned tracks' frames with them).
    cs: [f64; 4],
    sn: [f64; 4],
}

/// Rotate each track (eq. 3), scale and condense (eq. 5-6); `None` if the rotated `Kuu` is
/// not positive definite (or not finite). `k` must be symmetric.
$(#[$attr])*
fn condense_lanes(k: &[[f64; N_DOF]; N_DOF], x: &SampleInputs) -> Option<Cond> {
    let (mut cs, mut sn) = ([1.0; 4], [0.0; 4]);
    for i in 0..4 {
        if x.misalign_rad[i] != 0.0 {
            (sn[i], cs[i]) = sin_cos(x.misalign_rad[i]);
        }
    }
    let (cq, sq) = (Q::from_array(cs), Q::from_array(sn));
    // M = K T per row: (v, w, a) column blocks, each track's (v, w) columns mixed.
    let zero = Out {
        r: Q::zero(),
        a: Q::zero(),
    };
    let mut mv = [Q::zero(); N_DOF];
    let mut mw = [zero; N_DOF];
    for r in 0..N_DOF {
        let kr = &k[r];
        let kv = Q::from_array([kr[0], kr[1], kr[2], kr[3]]);
        let kw = Q::from_array([kr[4], kr[5], kr[6], kr[7]]);
        mv[r] = cq.mul(kv).sub(sq.mul(kw));
        mw[r] = Out {
            r: sq.mul(kv).add(cq.mul(kw)),
            a: Q::from_array([kr[8], kr[9], 0.0, 0.0]),
        };
    }
    // K' = T^t M: the roller rows (Kuu in `kuv`, Kup in `kup`), the prescribed rows (Kpp).
    let mut kuv = [[0.0; 4]; 4];
    let mut kup = [zero; 4];
    let mut kpp = [zero; 4];
    for i in 0..4 {
        let (c, s) = (Q::splat(cs[i]), Q::splat(sn[i]));
        kuv[i] = c.mul(mv[i]).sub(s.mul(mv[4 + i])).to_array();
        kup[i] = mw[i].scale(c).sub(mw[4 + i].scale(s));
        kpp[i] = mw[i].scale(s).add(mw[4 + i].scale(c));
    }
    let kaa = [mw[8].a, mw[9].a];
    let Chol4 {
        l10,
        l20,
        l30,
        l21,
        l31,
        l32,
        inv: [i0, i1, i2, i3],
    } = Chol4::factor(&kuv)?;
    // Y = L^-1 Kup; S = (Kpp - Y^t Y) scale; X = L^-t Y.
    let q = Q::splat;
    let y0 = kup[0].scale(q(i0));
    let y1 = kup[1].sub(y0.scale(q(l10))).scale(q(i1));
    let y2 = kup[2].sub(y0.scale(q(l20)).add(y1.scale(q(l21)))).scale(q(i2));
    let y3 = kup[3]
        .sub(y0.scale(q(l30)).add(y1.scale(q(l31))).add(y2.scale(q(l32))))
        .scale(q(i3));
    let sc = q(x.stiffness_scale);
    let mut sww = [[0.0; 4]; 4];
    let mut swa = [Q::zero(); 4];
    macro_rules! s_row {
        ($r:literal) => {{
            let y = [
                y0.r.lane::<$r>(),
                y1.r.lane::<$r>(),
                y2.r.lane::<$r>(),
                y3.r.lane::<$r>(),
            ];
            let o = kpp[$r].sub(
                y0.scale(y[0])
                    .add(y1.scale(y[1]))
                    .add(y2.scale(y[2]))
                    .add(y3.scale(y[3])),
            )
            .scale(sc);
            sww[$r] = o.r.to_array();
            swa[$r] = o.a;
        }};
    }
    s_row!(0);
    s_row!(1);
    s_row!(2);
    s_row!(3);
    let a0 = kaa[0]
        .sub(
            y0.a.mul(y0.a.lane::<0>())
                .add(y1.a.mul(y1.a.lane::<0>()))
                .add(y2.a.mul(y2.a.lane::<0>()))
                .add(y3.a.mul(y3.a.lane::<0>())),
        )
        .mul(sc)
        .to_array();
    let a1 = kaa[1]
        .sub(
            y0.a.mul(y0.a.lane::<1>())
                .add(y1.a.mul(y1.a.lane::<1>()))
                .add(y2.a.mul(y2.a.lane::<1>()))
                .add(y3.a.mul(y3.a.lane::<1>())),
        )
        .mul(sc)
        .to_array();
    let x3 = y3.scale(q(i3));
    let x2 = y2.sub(x3.scale(q(l32))).scale(q(i2));
    let x1 = y1.sub(x2.scale(q(l21)).add(x3.scale(q(l31)))).scale(q(i1));
    let x0 = y0
        .sub(x1.scale(q(l10)).add(x2.scale(q(l20))).add(x3.scale(q(l30))))
        .scale(q(i0));
    Some(Cond {
        sww,
        swa,
        saa: [a0[0], a0[1], a1[0], a1[1]],
        g: [x0, x1, x2, x3],
        cs,
        sn,
    })
}

/// The sample's data in lanes (rollers in lanes unless said otherwise).
#[derive(Debug, Clone, Copy)]
struct Lanes {
    k: Q,
    lo: Q,
    hi: Q,
    /// `S_ii + eps`, N/m; `eps mid_i`, `k lo_i`, `k hi_i`, N.
    sd: Q,
    emid: Q,
    klo: Q,
    khi: Q,
    /// Minus the load basis rows (stroke, along-track and normal aero load).
    nb: [Q; 3],
    /// Per roller `j`: column `j` of `G` (rolling friction load to the outputs) and of `S_aw`
    /// (roller position to the actuators, reaction half zero).
    g: [Out; 4],
    saw: [Q; 4],
    /// Actuator forces per unit stroke, per unit along-track and per unit normal aero load.
    sa: Q,
    ga: Q,
    gn: Q,
    /// `-mu` (rolling friction), and whether it is non-zero.
    neg_mu: Q,
    fric: bool,
    /// The interference rollers (slot narrower than the roller: `hi < lo`), which always press
    /// one face or both.
    base: u8,
}

impl Lanes {
    /// The lanes of condensed sample `cd` with inputs `x`, contact stiffness `k` (N/m) and
    /// rolling friction coefficient `mu`; the same quantities as the reference's contact
    /// problem (`stroke::contact_problem`).
    $(#[$attr])*
    fn new(cd: &Cond, x: &SampleInputs, k: f64, mu: f64) -> Lanes {
        let s = &cd.sww;
        let trace = (0..4).map(|i| s[i][i].abs()).sum::<f64>();
        let eps = EPS_REL * trace.max(1e-300) / 4.0;
        let (mid, half) = (
            Q::from_array(x.offset_m.head()),
            Q::splat(0.5).mul(Q::from_array(x.clearance_m.head())),
        );
        let (lo, hi) = (mid.sub(half), mid.add(half));
        let kq = Q::splat(k);
        let g = cd.g;
        let saw = cd.swa;
        // The load basis: per unit stroke, per unit along-track and normal aero load.
        let wa: [[f64; 4]; 4] = [
            saw[0].to_array(),
            saw[1].to_array(),
            saw[2].to_array(),
            saw[3].to_array(),
        ];
        let b0 = Q::from_array([
            wa[0][0] + wa[0][1],
            wa[1][0] + wa[1][1],
            wa[2][0] + wa[2][1],
            wa[3][0] + wa[3][1],
        ]);
        let quarter = Q::splat(-0.25);
        // The aerodynamic load on the panel resolved into each turned track's frame (see
        // `sample::TrackTurns`): per unit A, -cos(theta_j) / 4 along track j and -sin(theta_j) / 4
        // normal to it; per unit N, -sin(theta_j) / 4 along and cos(theta_j) / 4 normal.
        let (cs, sn) = (cd.cs, cd.sn);
        let gsum = ((g[0].scale(Q::splat(cs[0])).add(g[1].scale(Q::splat(cs[1]))))
            .add(g[2].scale(Q::splat(cs[2]))))
        .add(g[3].scale(Q::splat(cs[3])));
        let gsin = ((g[0].scale(Q::splat(sn[0])).add(g[1].scale(Q::splat(sn[1]))))
            .add(g[2].scale(Q::splat(sn[2]))))
        .add(g[3].scale(Q::splat(sn[3])));
        let (cq, sq) = (Q::from_array(cs), Q::from_array(sn));
        let ka = Q::splat(x.aero_scale);
        let a = &cd.saa;
        Lanes {
            k: kq,
            lo,
            hi,
            sd: Q::from_array([s[0][0], s[1][1], s[2][2], s[3][3]]).add(Q::splat(eps)),
            emid: Q::splat(eps).mul(mid),
            klo: kq.mul(lo),
            khi: kq.mul(hi),
            nb: [
                Q::zero().sub(b0),
                ka.mul(quarter.mul(sq).sub(quarter.mul(gsum.r))),
                ka.mul(Q::zero().sub(quarter.mul(gsin.r)).sub(quarter.mul(cq))),
            ],
            g,
            saw,
            sa: Q::from_array([a[0] + a[1], a[2] + a[3], 0.0, 0.0]),
            ga: ka.mul(quarter.mul(gsum.a)),
            gn: ka.mul(quarter.mul(gsin.a)),
            neg_mu: Q::splat(-mu),
            fric: mu > 0.0,
            base: hi.lt_mask(lo),
        }
    }
}

/// The LDL^t factors of every system a sample's contact states can have. Roller `i`'s
/// diagonal is `S_ii + eps + k n_i` with `n_i` its pressed faces, 0 or 1 (1 or 2 for an
/// interference roller); bit `i` of a *combination* says which. Row `i` of the factors depends
/// on the bits `0..=i` only, so each row is computed once for all its combinations, in lanes:
/// rows 0 and 1 in one vector (lane `b0 + 2 b1`; row 0 ignores `b1`), row 2 in two (`b2`), row
/// 3 in four (`b2 + 2 b3`). Per lane these are the operations of [`Ldlt4::factor_diag`] in its
/// order, so a state's factors have the bits of its own factorisation; the 16 systems cost
/// eight 4-wide divisions in a chain four deep, and a state none.
struct Factors {
    /// Row 0 and row 1 entries, indexed by bits 0 and 1 of the combination.
    l10: [f64; 4],
    l20: [f64; 4],
    l30: [f64; 4],
    i0: [f64; 4],
    l21: [f64; 4],
    l31: [f64; 4],
    i1: [f64; 4],
    /// Row 2, indexed by bits 0..3.
    l32: [f64; 8],
    i2: [f64; 8],
    /// Row 3, indexed by the combination.
    i3: [f64; 16],
    /// The entries of `W = L^-1` that are not an entry of `L` negated: `W_20` (by bits 0
    /// and 1), `W_31` and `W_30` (by bits 0..3).
    w20: [f64; 4],
    w31: [f64; 8],
    w30: [f64; 8],
    /// The combinations whose pivots are all positive and whose reciprocal pivots are finite
    /// (the test of [`Ldlt4::factor_diag`]).
    valid: u16,
}

impl Factors {
    $(#[$attr])*
    fn new(cd: &Cond, ln: &Lanes) -> Factors {
        let m = &cd.sww;
        let q = Q::splat;
        // The two diagonals per roller (the state's `sd + k n` as in `State::new`).
        let n_lo = Q::from_array(BITS[usize::from(ln.base)]);
        let dl = ln.sd.add(ln.k.mul(n_lo)).to_array();
        let dh = ln.sd.add(ln.k.mul(n_lo.add(q(1.0)))).to_array();
        let (t10, t20, t30) = (q(m[1][0]), q(m[2][0]), q(m[3][0]));
        let (one, zero, inf) = (q(1.0), Q::zero(), q(f64::INFINITY));
        let d0 = Q::from_array([dl[0], dh[0], dl[0], dh[0]]);
        let i0 = one.div(d0);
        let (l10, l20, l30) = (t10.mul(i0), t20.mul(i0), t30.mul(i0));
        let d1 = Q::from_array([dl[1], dl[1], dh[1], dh[1]]).sub(l10.mul(t10));
        let i1 = one.div(d1);
        let t21 = q(m[2][1]).sub(l20.mul(t10));
        let t31 = q(m[3][1]).sub(l30.mul(t10));
        let (l21, l31) = (t21.mul(i1), t31.mul(i1));
        let t32 = q(m[3][2]).sub(l30.mul(t20)).sub(l31.mul(t21));
        let (p20, p21) = (l20.mul(t20), l21.mul(t21));
        let d2 = [q(dl[2]).sub(p20).sub(p21), q(dh[2]).sub(p20).sub(p21)];
        let i2 = [one.div(d2[0]), one.div(d2[1])];
        let l32 = [t32.mul(i2[0]), t32.mul(i2[1])];
        let (p30, p31) = (l30.mul(t30), l31.mul(t31));
        let w20 = l21.mul(l10).sub(l20);
        let w10 = zero.sub(l10);
        let w31 = [l32[0].mul(l21).sub(l31), l32[1].mul(l21).sub(l31)];
        let w30 = [
            zero.sub(l30.add(l31.mul(w10)).add(l32[0].mul(w20))),
            zero.sub(l30.add(l31.mul(w10)).add(l32[1].mul(w20))),
        ];
        let ok01 = zero.lt_mask(d0) & zero.lt_mask(d1);
        let mut i3 = [0.0; 16];
        let mut valid = 0u16;
        for v in 0..4 {
            let (b2, b3) = (v & 1, v >> 1);
            let d3 = q(if b3 == 0 { dl[3] } else { dh[3] })
                .sub(p30)
                .sub(p31)
                .sub(l32[b2].mul(t32));
            let i = one.div(d3);
            let sum = i0.add(i1).add(i2[b2]).add(i);
            let ok = ok01 & zero.lt_mask(d2[b2]) & zero.lt_mask(d3) & sum.abs().lt_mask(inf);
            valid |= u16::from(ok) << (4 * v);
            i3[4 * v..4 * v + 4].copy_from_slice(&i.to_array());
        }
        let halves = |h: [Q; 2]| {
            let (a, b) = (h[0].to_array(), h[1].to_array());
            [a[0], a[1], a[2], a[3], b[0], b[1], b[2], b[3]]
        };
        Factors {
            l10: l10.to_array(),
            l20: l20.to_array(),
            l30: l30.to_array(),
            i0: i0.to_array(),
            l21: l21.to_array(),
            l31: l31.to_array(),
            i1: i1.to_array(),
            l32: halves(l32),
            i2: halves(i2),
            i3,
            w20: w20.to_array(),
            w31: halves(w31),
            w30: halves(w30),
            valid,
        }
    }

    /// The positions of state `key` with right-hand side `rhs`, for the test of the state:
    /// `z = W^t D^-1 W rhs` with the explicit `W = L^-1`, as two rounds of three independent
    /// 4-wide products (the triangular solves are a chain of six), so within rounding of the
    /// map's positions ([`State::z`]) but not their bits. `None` if the state's system is not
    /// positive definite.
    $(#[$attr])*
    fn positions(&self, ln: &Lanes, key: u8, rhs: Q) -> Option<Q> {
        let l = self.of(ln, key)?;
        let c = Factors::combination(ln, key);
        let (w10, w20, w30) = (-l.l10, self.w20[c & 3], self.w30[c & 7]);
        let (w21, w31, w32) = (-l.l21, self.w31[c & 7], -l.l32);
        let inv = Q::from_array(l.inv_d);
        // y = W rhs (W unit lower triangular), by columns of W.
        let y = rhs
            .add(Q::from_array([0.0, w10, w20, w30]).mul(rhs.lane::<0>()))
            .add(
                Q::from_array([0.0, 0.0, w21, w31])
                    .mul(rhs.lane::<1>())
                    .add(Q::from_array([0.0, 0.0, 0.0, w32]).mul(rhs.lane::<2>())),
            );
        // z = W^t u with u = D^-1 y, by rows of W.
        let u = y.mul(inv);
        Some(
            u.add(Q::from_array([w10, 0.0, 0.0, 0.0]).mul(u.lane::<1>()))
                .add(
                    Q::from_array([w20, w21, 0.0, 0.0])
                        .mul(u.lane::<2>())
                        .add(Q::from_array([w30, w31, w32, 0.0]).mul(u.lane::<3>())),
                ),
        )
    }

    /// The combination of state `key`: bit `i` set where roller `i` presses one face more
    /// than it must (any face; the second face for an interference roller).
    #[inline(always)]
    fn combination(ln: &Lanes, key: u8) -> usize {
        usize::from((key & 0xf) ^ (key >> 4) ^ ln.base)
    }

    /// The factors of state `key`, `None` if its system is not positive definite.
    #[inline(always)]
    fn of(&self, ln: &Lanes, key: u8) -> Option<Ldlt4> {
        let c = Factors::combination(ln, key);
        let (a, b) = (c & 3, c & 7);
        (self.valid & (1 << c) != 0).then(|| Ldlt4 {
            l10: self.l10[a],
            l20: self.l20[a],
            l30: self.l30[a],
            l21: self.l21[a],
            l31: self.l31[a],
            l32: self.l32[b],
            inv_d: [self.i0[a], self.i1[a], self.i2[b], self.i3[c]],
        })
    }
}

/// A factored contact state of the linear law with its map and output columns.
#[derive(Debug, Clone, Copy)]
struct State {
    /// Rollers pressing the lower face (bit `i`: roller `i`) and the upper face (bit `4 + i`).
    key: u8,
    /// Roller positions `z(c) = zt[0] + c0 zt[1] + c1 zt[2] + c2 zt[3]`, m.
    zt: [Q; 4],
}

impl State {
    /// State `key` with its factors from `f`, and its map; `None` if the system is not
    /// positive definite or the map is not finite.
    $(#[$attr])*
    fn new(f: &Factors, ln: &Lanes, key: u8) -> Option<State> {
        let r0 = State::rhs(ln, key);
        let l = f.of(ln, key)?;
        // Rows per roller, the four right-hand sides (1, c0, c1, c2) in lanes.
        let [r0, r1, r2, r3] = Q::transpose([r0, ln.nb[0], ln.nb[1], ln.nb[2]]);
        let s = Q::splat;
        let r1 = r1.sub(s(l.l10).mul(r0));
        let r2 = r2.sub(s(l.l20).mul(r0).add(s(l.l21).mul(r1)));
        let r3 = r3.sub(s(l.l30).mul(r0).add(s(l.l31).mul(r1)).add(s(l.l32).mul(r2)));
        let r3 = r3.mul(s(l.inv_d[3]));
        let r2 = r2.mul(s(l.inv_d[2])).sub(s(l.l32).mul(r3));
        let r1 = r1
            .mul(s(l.inv_d[1]))
            .sub(s(l.l21).mul(r2).add(s(l.l31).mul(r3)));
        let r0 = r0
            .mul(s(l.inv_d[0]))
            .sub(s(l.l10).mul(r1).add(s(l.l20).mul(r2)).add(s(l.l30).mul(r3)));
        let zt = Q::transpose([r0, r1, r2, r3]);
        let sum = (zt[0].add(zt[1])).add(zt[2].add(zt[3]));
        sum.all_finite().then_some(State { key, zt })
    }

    /// The constant part of state `key`'s right-hand side: `eps mid_i` plus its face terms
    /// ([`State::faces`]), N.
    $(#[$attr])*
    fn rhs(ln: &Lanes, key: u8) -> Q {
        ln.emid.add(State::faces(ln, key))
    }

    /// `k lo_i` or `k hi_i` per face roller `i` presses in state `key`, N.
    $(#[$attr])*
    fn faces(ln: &Lanes, key: u8) -> Q {
        let (lf, uf) = (
            Q::from_array(BITS[usize::from(key & 0xf)]),
            Q::from_array(BITS[usize::from(key >> 4)]),
        );
        lf.mul(ln.klo).add(uf.mul(ln.khi))
    }

    $(#[$attr])*
    fn z(&self, c: &[Q; 3]) -> Q {
        let t = &self.zt;
        t[0].add(c[0].mul(t[1]))
            .add(c[1].mul(t[2]))
            .add(c[2].mul(t[3]))
    }

    /// The state the positions `z` imply: which faces each roller is beyond (the reference's
    /// linear-law state update), as a key.
    $(#[$attr])*
    fn implied(ln: &Lanes, z: Q) -> u8 {
        z.lt_mask(ln.lo) | (ln.hi.lt_mask(z) << 4)
    }
}

/// A state's outputs as an affine function of the roller positions:
/// `y = base + sum_j col[j] z_j` (plus the actuators' direct load terms).
#[derive(Debug, Clone, Copy)]
struct Columns {
    col: [Out; 4],
    base: Out,
}

impl Columns {
    /// Per roller `j`: its reaction `-k n_j z_j + delta_j` (face forces at zero penetration
    /// `delta`), its position to the actuators through `S_aw`, and its rolling friction load
    /// `fp_j z_j + fq_j` to every output through `G`.
    $(#[$attr])*
    fn new(ln: &Lanes, key: u8) -> Columns {
        let (lower, upper) = (key & 0xf, key >> 4);
        let (lf, uf) = (
            Q::from_array(BITS[usize::from(lower)]),
            Q::from_array(BITS[usize::from(upper)]),
        );
        let gamma = Q::zero().sub(ln.k.mul(lf.add(uf))).to_array();
        let mut col = [Out {
            r: Q::zero(),
            a: Q::zero(),
        }; 4];
        for j in 0..4 {
            let mut e = [0.0; 4];
            e[j] = gamma[j];
            col[j] = Out {
                r: Q::from_array(e),
                a: ln.saw[j],
            };
        }
        let mut base = Out {
            r: lf.mul(ln.klo).add(uf.mul(ln.khi)),
            a: Q::zero(),
        };
        if ln.fric {
            let fp = ln.neg_mu.mul(ln.k.mul(uf.sub(lf))).to_array();
            let fq = ln.neg_mu.mul(lf.mul(ln.klo).sub(uf.mul(ln.khi))).to_array();
            for j in 0..4 {
                col[j] = col[j].add(ln.g[j].scale(Q::splat(fp[j])));
                base = base.add(ln.g[j].scale(Q::splat(fq[j])));
            }
        }
        Columns { col, base }
    }

    /// The outputs at positions `z` and load coefficients `c`.
    $(#[$attr])*
    fn at(&self, ln: &Lanes, c: &[Q; 3], z: Q) -> Out {
        let y = self.base.add(self.col[0].scale(z.lane::<0>()));
        let y = y.add(self.col[1].scale(z.lane::<1>()));
        let y = y.add(self.col[2].scale(z.lane::<2>()));
        let mut y = y.add(self.col[3].scale(z.lane::<3>()));
        y.a = y.a.add(ln.sa.mul(c[0]).add(ln.ga.mul(c[1])).add(ln.gn.mul(c[2])));
        y
    }

    /// The outputs of state `st` as an affine function of `c`: `yt[0] + c0 yt[1] + c1 yt[2] +
    /// c2 yt[3]`, the columns folded through its map.
    $(#[$attr])*
    fn fold(&self, ln: &Lanes, st: &State) -> [Out; 4] {
        let mut yt = [Out {
            r: Q::zero(),
            a: Q::zero(),
        }; 4];
        for (c, row) in yt.iter_mut().enumerate() {
            let zc = st.zt[c];
            let y = self.col[0].scale(zc.lane::<0>());
            let y = y.add(self.col[1].scale(zc.lane::<1>()));
            let y = y.add(self.col[2].scale(zc.lane::<2>()));
            let y = y.add(self.col[3].scale(zc.lane::<3>()));
            *row = if c == 0 { self.base.add(y) } else { y };
        }
        yt[1].a = yt[1].a.add(ln.sa);
        yt[2].a = yt[2].a.add(ln.ga);
        yt[3].a = yt[3].a.add(ln.gn);
        yt
    }
}

/// A step's load coefficients, each in every lane.
$(#[$attr])*
fn coef(l: &StepLoad) -> [Q; 3] {
    let c = coefficients(l);
    [Q::splat(c[0]), Q::splat(c[1]), Q::splat(c[2])]
}

/// Folded outputs at `c`.
$(#[$attr])*
fn folded_at(yt: &[Out; 4], c: &[Q; 3]) -> Out {
    yt[0]
        .add(yt[1].scale(c[0]))
        .add(yt[2].scale(c[1]))
        .add(yt[3].scale(c[2]))
}

/// Running peaks over the steps: |reaction| per roller; |force| per actuator and the first
/// step it peaks at (`at` is the current step).
#[derive(Debug, Clone, Copy)]
struct Peaks {
    r: Q,
    a: Q,
    step: Q,
    at: Q,
    one: Q,
}

impl Peaks {
    $(#[$attr])*
    fn record(&mut self, y: &Out) {
        self.r = y.r.abs().max_of(self.r);
        let m = y.a.abs();
        self.step = self.a.lt_select(m, self.at, self.step);
        self.a = m.max_of(self.a);
        self.at = self.at.add(self.one);
    }
}

/// Where the walk is: the step, its load coefficients, and the positions of the current state
/// there.
struct Cursor {
    step: usize,
    c: [Q; 3],
    z: Q,
}

/// How a scan ended.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Scanned {
    /// At the end of the stroke.
    End,
    /// At a step the state does not hold at.
    Left,
    /// At the step limit, where the state still holds.
    Holds,
}

/// Record the steps from `cur` on in state `st` (which holds at `cur`), with its outputs
/// folded (`yt`) or from its columns, until it does not hold or the step `until`.
#[allow(clippy::too_many_arguments)]
$(#[$attr])*
fn scan<const FOLDED: bool>(
    ln: &Lanes,
    st: &State,
    cols: &Columns,
    yt: &[Out; 4],
    steps: &[StepLoad],
    until: usize,
    cur: &mut Cursor,
    peaks: &mut Peaks,
    observe: &mut impl FnMut(&StepResult),
) -> Scanned {
    loop {
        let y = if FOLDED {
            folded_at(yt, &cur.c)
        } else {
            cols.at(ln, &cur.c, cur.z)
        };
        peaks.record(&y);
        observe(&{
            let (r, a) = (y.r.to_array(), y.a.to_array());
            step_result(
                &steps[cur.step],
                cur.step,
                &[r[0], r[1], r[2], r[3], a[0], a[1]],
                cur.z.to_array(),
            )
        });
        cur.step += 1;
        if cur.step == steps.len() {
            return Scanned::End;
        }
        cur.c = coef(&steps[cur.step]);
        cur.z = st.z(&cur.c);
        if State::implied(ln, cur.z) != st.key {
            return Scanned::Left;
        }
        if cur.step == until {
            return Scanned::Holds;
        }
    }
}

/// Solve sample `x` of panel stiffness `k` (canonical order, N/m) along the stroke with
/// linear contact of stiffness `k_contact` (N/m) and rolling friction `mu`; `observe` sees
/// every step (the summary-only call passes a no-op, which compiles away). `None` if the
/// condensation or a state cannot be factored, or a step's active-set iteration does not
/// settle (the caller then solves with the reference).
$(#[$attr])*
pub(crate) fn solve(
    k: &[[f64; N_DOF]; N_DOF],
    x: &SampleInputs,
    k_contact: f64,
    mu: f64,
    steps: &[StepLoad],
    observe: &mut impl FnMut(&StepResult),
) -> Option<SolveSummary> {
    let cd = condense_lanes(k, x)?;
    let n = steps.len();
    let mut sum = empty_summary();
    if n == 0 {
        return Some(sum);
    }
    let ln = Lanes::new(&cd, x, k_contact, mu);
    let mut peaks = Peaks {
        r: Q::zero(),
        a: Q::zero(),
        step: Q::zero(),
        at: Q::zero(),
        one: Q::splat(1.0),
    };
    let mut cur = Cursor {
        step: 0,
        c: coef(&steps[0]),
        z: Q::zero(),
    };
    let unused = [Out {
        r: Q::zero(),
        a: Q::zero(),
    }; 4];
    let factors = Factors::new(&cd, &ln);
    // The state to try next, and the updates at this step so far. The stroke starts with
    // every interference roller pressing both faces (at zero load it sits at its slot's
    // middle, inside both) and every other roller free.
    let (mut key, mut it) = (ln.base | (ln.base << 4), 0);
    loop {
        // Settle the step: the reference's active-set iteration, each candidate tried at the
        // step's loads (its positions through `W`); the state that holds gets its map, and
        // the step's positions from there.
        // A candidate's right-hand side is `emid + p` (`p` the step's load part) plus `k lo`
        // or `k hi` at the rollers pressing a face: from the key for the first, from the
        // comparisons that made it for the others.
        let p = (ln.nb[0].mul(cur.c[0]).add(ln.nb[1].mul(cur.c[1]))).add(ln.nb[2].mul(cur.c[2]));
        let emid_p = ln.emid.add(p);
        let mut faces = State::faces(&ln, key);
        loop {
            let z = factors.positions(&ln, key, emid_p.add(faces))?;
            if !z.all_finite() {
                return None;
            }
            let next = State::implied(&ln, z);
            if next == key {
                break;
            }
            it += 1;
            if it >= MAX_STATE_UPDATES {
                return None;
            }
            key = next;
            faces = z.lt_and(ln.lo, ln.klo).add(ln.hi.lt_and(z, ln.khi));
        }
        let st = State::new(&factors, &ln, key)?;
        cur.z = st.z(&cur.c);
        sum.contact_iterations += it;
        let cols = Columns::new(&ln, st.key);
        // The state's first steps from its columns, the rest (if it still holds and enough
        // steps are left) with its outputs folded.
        let until = if n - cur.step >= UNFOLDED + FOLD_MIN_LEFT {
            cur.step + UNFOLDED
        } else {
            n
        };
        let mut end = scan::<false>(
            &ln, &st, &cols, &unused, steps, until, &mut cur, &mut peaks, observe,
        );
        if end == Scanned::Holds {
            let yt = cols.fold(&ln, &st);
            end = scan::<true>(&ln, &st, &cols, &yt, steps, n, &mut cur, &mut peaks, observe);
        }
        if end == Scanned::End {
            break;
        }
        // The state does not hold at this step: the first update.
        let next = State::implied(&ln, cur.z);
        (key, it) = (next, 1);
    }
    finish(&mut sum, &peaks, steps);
    Some(sum)
}

/// For tests: whether the factor table of sample `x` (contact stiffness `k_contact`, N/m)
/// gives every combination the bits of its state's own factorisation
/// ([`Ldlt4::factor_diag`], the same validity), and `W L = I` to `tol` (relative to the
/// products' magnitudes) where it is valid; `None` if the sample does not condense.
#[cfg(test)]
$(#[$attr])*
pub(crate) fn factor_table_matches(
    k: &[[f64; N_DOF]; N_DOF],
    x: &SampleInputs,
    k_contact: f64,
    tol: f64,
) -> Option<bool> {
    let cd = condense_lanes(k, x)?;
    let ln = Lanes::new(&cd, x, k_contact, 0.0);
    let f = Factors::new(&cd, &ln);
    let bits = |l: &Ldlt4| {
        [l.l10, l.l20, l.l30, l.l21, l.l31, l.l32, l.inv_d[0], l.inv_d[1], l.inv_d[2], l.inv_d[3]]
            .map(f64::to_bits)
    };
    let mut ok = true;
    for c in 0..16usize {
        // A state of combination `c`: a roller of bit 1 presses its lower face (both faces if
        // it is an interference roller), one of bit 0 none (its lower face if interference).
        let (b, i) = (c as u8, ln.base);
        let (lower, upper) = ((b | i) & 0xf, b & i);
        let key = lower | (upper << 4);
        let n = Q::from_array(BITS[usize::from(lower)]).add(Q::from_array(BITS[usize::from(upper)]));
        let want = Ldlt4::factor_diag(&cd.sww, &ln.sd.add(ln.k.mul(n)).to_array());
        match (want, f.of(&ln, key)) {
            (None, None) => {}
            (Some(w), Some(g)) => {
                ok &= bits(&w) == bits(&g);
                let l = [
                    [1.0, 0.0, 0.0, 0.0],
                    [g.l10, 1.0, 0.0, 0.0],
                    [g.l20, g.l21, 1.0, 0.0],
                    [g.l30, g.l31, g.l32, 1.0],
                ];
                let wm = [
                    [1.0, 0.0, 0.0, 0.0],
                    [-g.l10, 1.0, 0.0, 0.0],
                    [f.w20[c & 3], -g.l21, 1.0, 0.0],
                    [f.w30[c & 7], f.w31[c & 7], -g.l32, 1.0],
                ];
                for r in 0..4 {
                    for col in 0..4 {
                        let p: f64 = (0..4).map(|m| wm[r][m] * l[m][col]).sum();
                        let size: f64 = (0..4).map(|m| (wm[r][m] * l[m][col]).abs()).sum();
                        let eye = if r == col { 1.0 } else { 0.0 };
                        ok &= (p - eye).abs() <= tol * size.max(1.0);
                    }
                }
            }
            _ => ok = false,
        }
    }
    Some(ok)
}

/// Write the peaks into the summary. The peak goes to the first (step, actuator) that attains
/// it, as in the reference: each actuator's peak step is its first, and a tie between the
/// actuators goes to the earlier step, then to actuator 1.
$(#[$attr])*
fn finish(sum: &mut SolveSummary, peaks: &Peaks, steps: &[StepLoad]) {
    let (pa, ps) = (peaks.a.to_array(), peaks.step.to_array());
    let a = usize::from(pa[1] > pa[0] || (pa[1] == pa[0] && ps[1] < ps[0]));
    let max_step = ps[a] as usize;
    sum.max_actuator_force_n = pa[a];
    sum.max_actuator = a;
    sum.max_step = max_step;
    sum.max_stroke_m = if pa[a] > 0.0 {
        steps[max_step].stroke_m
    } else {
        0.0
    };
    sum.per_actuator_max_n = [pa[0], pa[1]].into();
    sum.per_roller_max_n = peaks.r.to_array().into();
}
    };
}

/// The walk with portable lanes.
pub(crate) mod portable {
    use super::super::quad::P4;
    spring_walk!(P4, #[inline(always)]);
}

/// The walk compiled for AVX2 with AVX lanes. Its functions may only run on a CPU with AVX2.
#[cfg(target_arch = "x86_64")]
pub(crate) mod avx2 {
    use super::super::quad::X4;
    spring_walk!(X4, #[target_feature(enable = "avx2")] #[inline]);
}
