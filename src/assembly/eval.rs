//! The per-sample evaluation of the compiled plan, generic over the number of lanes.
//!
//! One kernel, [`Assembly::eval_lanes`], places every part and evaluates every measure for `N`
//! samples at once (`N = 1`: one sample; `N = 4`: the Monte Carlo's four-sample pass). The plan
//! decides every branch (step kinds, datum kinds, which features rotate), so all lanes follow the
//! same path through it; the few value-dependent choices are made per lane (see `lanes.rs`), and
//! the operations are the same in the same order whatever `N` is, so lane `i` of a four-lane pass
//! is bit for bit the one-lane evaluation of sample `i`. A check that fails in any lane (sampled
//! geometry too degenerate to build a frame) fails the pass: the caller evaluates that pass's
//! samples one by one, which gives each its own result or error.
//!
//! The plan also says which columns of each frame's rotation are ever read
//! ([`Derived::frame_cols`](super::model::Derived), e.g. only the z axis of a datum plane, only
//! the translation of a roller): wherever the kernel writes a frame or a measured world pose it
//! computes only those columns, each with the same operations as the whole product would, and
//! leaves the others stale.

use nalgebra::{Matrix3, Vector3};

use super::fit_lanes::best_fit_l;
use super::lanes::{
    L, M3, PoseL, V3, add3, cmat_vec, column, cross3, div3, dot3, dot3c, exp_so3, exp_so3_column,
    mat_mul, mat_vec, norm_sq3, scale3, select, select3, set_column, sin_cos_turns,
    so3_coefficients, splat3, sub3,
};
use super::model::{
    Assembly, Effect, EvalError, FeatureKind, FloatKind, FloatSlot, MeasureKind, StackSource, Step,
    TrackReference, Variation,
};

/// Working memory of the kernel for `N` lanes, allocated once per batch.
#[derive(Debug, Clone)]
pub(crate) struct Work<const N: usize> {
    /// Input values (input order).
    pub values: Vec<L<N>>,
    /// Measure values (measure order).
    pub out: Vec<L<N>>,
    dev: Vec<[L<N>; 6]>,
    size: Vec<L<N>>,
    frame: Vec<PoseL<N>>,
    /// Part poses of the last evaluation.
    pub part: Vec<PoseL<N>>,
    part_identity: Vec<bool>,
    world: Vec<PoseL<N>>,
    pub(super) variation: Vec<L<N>>,
    float: Vec<L<N>>,
    /// Track misalignment offsets at full stroke shared by measures
    /// ([`Derived::delta_slot`](super::model::Derived)), m.
    delta: Vec<L<N>>,
    /// Best-fit point pairs of all lanes, and one lane's points for the fit.
    pairs: Vec<(V3<N>, V3<N>)>,
    pts_a: Vec<Vector3<f64>>,
    pts_b: Vec<Vector3<f64>>,
}

/// A datum feature as a datum reference frame reads it: its frame's z column (plane normal or
/// axis direction) and its origin, m.
#[derive(Debug, Clone, Copy)]
struct Datum<const N: usize> {
    z: V3<N>,
    t: V3<N>,
    kind: FeatureKind,
}

/// Lane `i` of a vector as an nalgebra vector.
#[inline(always)]
fn lane3<const N: usize>(v: &V3<N>, i: usize) -> Vector3<f64> {
    Vector3::new(v[0].0[i], v[1].0[i], v[2].0[i])
}

/// `v * s` with a constant `s`.
#[inline(always)]
fn scale3c<const N: usize>(v: &V3<N>, s: f64) -> V3<N> {
    [v[0] * s, v[1] * s, v[2] * s]
}

/// A constant vector from nalgebra's.
#[inline(always)]
fn arr(v: &Vector3<f64>) -> [f64; 3] {
    [v.x, v.y, v.z]
}

impl Assembly {
    /// Fresh working memory for `N` lanes.
    pub(crate) fn work<const N: usize>(&self) -> Work<N> {
        let nf = self.features.len();
        let frames: Vec<PoseL<N>> = self.derived.frames.iter().map(PoseL::splat).collect();
        // The largest best fit's pairs: the scratch it fills never grows.
        let fit = self
            .steps
            .iter()
            .map(|st| match st {
                Step::BestFit { pairs, .. } => pairs.len(),
                _ => 0,
            })
            .max()
            .unwrap_or(0);
        Work {
            values: vec![L::splat(0.0); self.inputs.len()],
            out: vec![L::splat(0.0); self.measures.len()],
            dev: vec![[L::splat(0.0); 6]; nf],
            size: self.derived.sizes.iter().map(|&x| L::splat(x)).collect(),
            frame: frames.clone(),
            part: vec![PoseL::identity(); self.parts.len()],
            part_identity: vec![true; self.parts.len()],
            world: frames,
            variation: self
                .derived
                .variations
                .iter()
                .map(|&x| L::splat(x))
                .collect(),
            float: vec![L::splat(0.5); self.float_slots],
            delta: vec![L::splat(0.0); self.derived.delta_slots],
            pairs: Vec::with_capacity(fit),
            pts_a: Vec::with_capacity(fit),
            pts_b: Vec::with_capacity(fit),
        }
    }

    /// Evaluates every measure for the `N` samples whose inputs are in `s.values`, into `s.out`.
    #[inline(always)]
    pub(crate) fn eval_lanes<const N: usize>(&self, s: &mut Work<N>) -> Result<(), EvalError> {
        let d = &self.derived;
        // Sizes and variation values without an input keep the nominal value they start with.
        for &f in &d.sized {
            s.size[f] = L::splat(d.sizes[f]);
        }
        for &v in &d.varied {
            s.variation[v] = L::splat(d.variations[v]);
        }
        // A part not yet placed sits at its drawn position (its jig).
        for (p, id) in s.part.iter_mut().zip(s.part_identity.iter_mut()) {
            *p = PoseL::identity();
            *id = true;
        }
        for &(i, _, _) in &d.deviated {
            s.dev[i] = [L::splat(0.0); 6];
        }
        for &(i, cols) in &d.reset {
            let (f, frame) = (&d.frames[i], &mut s.frame[i]);
            for j in 0..3 {
                if cols.has(j) {
                    set_column(&mut frame.r, j, &splat3(&[f.r[0][j], f.r[1][j], f.r[2][j]]));
                }
            }
            frame.t = splat3(&f.t);
        }
        {
            let dev = s.dev.as_flattened_mut();
            let v = &s.values;
            for &(k, i) in &d.ops.dev {
                dev[k] += v[i];
            }
            for &(f, i) in &d.ops.size {
                s.size[f] += v[i];
            }
            for &(t, i) in &d.ops.variation {
                s.variation[t] += v[i];
            }
            for &(slot, i) in &d.ops.float {
                s.float[slot] = v[i];
            }
        }
        // Position bonus reads the sampled sizes.
        for &(k, effect) in &d.bonus {
            if let Effect::PositionBonus {
                feature,
                axis,
                zone,
                condition_size,
                sign,
            } = effect
            {
                let bonus = ((s.size[feature] - condition_size) * sign).max(0.0);
                s.dev[feature][3 + axis] += s.values[k] * (zone + bonus) / zone;
            }
        }
        // The deviated frame f * (exp(w), t) = (R exp(w), R t + p), only the columns read.
        for &(i, rotates, cols) in &d.deviated {
            let f = &d.frames[i];
            let dv = s.dev[i];
            let frame = &mut s.frame[i];
            if rotates {
                let w = [dv[0], dv[1], dv[2]];
                let (a, b) = so3_coefficients(&w);
                for j in 0..3 {
                    if cols.has(j) {
                        let c = cmat_vec(&f.r, &exp_so3_column(&w, a, b, j));
                        set_column(&mut frame.r, j, &c);
                    }
                }
            } else {
                // A pure translation in the feature frame: f * (I, t) = (R, R t + p).
                for j in 0..3 {
                    if cols.has(j) {
                        set_column(&mut frame.r, j, &splat3(&[f.r[0][j], f.r[1][j], f.r[2][j]]));
                    }
                }
            }
            let rt = cmat_vec(&f.r, &[dv[3], dv[4], dv[5]]);
            frame.t = [rt[0] + f.t[0], rt[1] + f.t[1], rt[2] + f.t[2]];
        }
        // Twist: a feature at nominal station y along the axis turns by rate * y about the axis.
        for (vi, members) in &d.twist_members {
            self.twist_frames(s, *vi, members, false);
        }
        // Features made from the datum frame of a twisted part move with that frame.
        for fd in &d.from_datums {
            self.move_with_datum_frame(s, fd)?;
        }
        for (k, step) in self.steps.iter().enumerate() {
            if let Step::Release { variation, replay } = step {
                self.twist_frames(s, *variation, &d.release_members[k], true);
                for &j in replay {
                    self.place(s, &self.steps[j])
                        .map_err(|e| self.step_error(j, e))?;
                }
            } else {
                self.place(s, step).map_err(|e| self.step_error(k, e))?;
            }
        }
        for &(i, cols) in &d.measured {
            for j in 0..3 {
                if cols.has(j) {
                    let c = self.world_col(s, i, j);
                    set_column(&mut s.world[i].r, j, &c);
                }
            }
            s.world[i].t = self.world_t(s, i);
        }
        for k in 0..self.measures.len() {
            s.out[k] = self.measure_l(s, k)?;
        }
        Ok(())
    }

    /// Turns the features `members` (feature, station along the axis) of twist `vi` by the
    /// twist at their station (`undo`: back by it), only the columns read; lanes whose rate is
    /// zero keep their bits.
    #[inline(always)]
    fn twist_frames<const N: usize>(
        &self,
        s: &mut Work<N>,
        vi: usize,
        members: &[(usize, f64)],
        undo: bool,
    ) {
        let d = &self.derived;
        let Variation::Twist { origin, axis, .. } = &self.variations[vi] else {
            return;
        };
        let (origin, axis) = (splat3::<N>(&arr(origin)), arr(axis));
        let rate = s.variation[vi];
        if rate.all(|r| r == 0.0) {
            return;
        }
        let still: [bool; N] = rate.0.map(|r| r == 0.0);
        let any_still = still.iter().any(|&z| z);
        for &(i, station) in members {
            let a = if undo {
                -(rate * station)
            } else {
                rate * station
            };
            let r = exp_so3(&[a * axis[0], a * axis[1], a * axis[2]]);
            let cols = d.frame_cols[i];
            let f = &mut s.frame[i];
            // Column j of r f.r is r times column j of f.r: only the columns read.
            for j in 0..3 {
                if cols.has(j) {
                    let old = column(&f.r, j);
                    let moved = mat_vec(&r, &old);
                    let c = if any_still {
                        select3(still, &old, &moved)
                    } else {
                        moved
                    };
                    set_column(&mut f.r, j, &c);
                }
            }
            let moved = add3(&origin, &mat_vec(&r, &sub3(&f.t, &origin)));
            f.t = if any_still {
                select3(still, &f.t, &moved)
            } else {
                moved
            };
        }
    }

    /// Moves the features of `fd` by the rigid motion of their part's datum reference frame
    /// from its drawn pose to the pose the (twisted, deviated) datums give it now.
    #[inline(always)]
    fn move_with_datum_frame<const N: usize>(
        &self,
        s: &mut Work<N>,
        fd: &super::model::FromDatums,
    ) -> Result<(), EvalError> {
        let [Some(a), Some(b)] = [fd.datums[0], fd.datums[1]] else {
            return Err(EvalError("a datum frame needs datums A and B".into()));
        };
        #[allow(clippy::manual_map)]
        let c = match fd.datums[2] {
            Some(c) => Some(self.own_datum(s, c)),
            None => None,
        };
        let now = drf_l(
            &self.own_datum(s, a),
            &self.own_datum(s, b),
            c.as_ref(),
            true,
            None,
        )?;
        let g = now.mul(&PoseL::splat(&fd.drawn_inverse));
        for &i in &fd.features {
            let cols = self.derived.frame_cols[i];
            let f = &mut s.frame[i];
            for j in 0..3 {
                if cols.has(j) {
                    let c = mat_vec(&g.r, &column(&f.r, j));
                    set_column(&mut f.r, j, &c);
                }
            }
            f.t = add3(&mat_vec(&g.r, &f.t), &g.t);
        }
        Ok(())
    }

    /// The drawn datum reference frame of datums A, B[, C] of one part (as a located part's
    /// own datums build it), from the features' drawn frames.
    pub(crate) fn drawn_datum_frame(
        &self,
        datums: [Option<usize>; 3],
    ) -> Result<crate::geometry::Pose, EvalError> {
        let datum = |i: usize| {
            let f = &self.features[i].frame;
            let (r, t) = (f.rot(), f.trans());
            Datum::<1> {
                z: splat3(&[r[(0, 2)], r[(1, 2)], r[(2, 2)]]),
                t: splat3(&[t.x, t.y, t.z]),
                kind: self.features[i].kind,
            }
        };
        let [Some(a), Some(b)] = [datums[0], datums[1]] else {
            return Err(EvalError("a datum frame needs datums A and B".into()));
        };
        let c = datums[2].map(datum);
        Ok(drf_l(&datum(a), &datum(b), c.as_ref(), true, None)?.lane(0))
    }

    /// `e` of step `k` (0-based), with the step named: `step 3 (locate flap): ...` (built only
    /// when a sample fails).
    #[cold]
    fn step_error(&self, k: usize, e: EvalError) -> EvalError {
        EvalError(format!("step {} ({}): {}", k + 1, self.step_name(k), e.0))
    }

    /// What step `k` (0-based) does, in a few words: `locate flap`, `drill wing.hole1`.
    pub fn step_name(&self, k: usize) -> String {
        let part = |p: &usize| self.parts[*p].name.as_str();
        match &self.steps[k] {
            Step::Fixed { part: p } => format!("fix {}", part(p)),
            Step::Locate { part: p, .. } => format!("locate {}", part(p)),
            Step::BestFit { part: p, .. } => format!("best-fit {}", part(p)),
            Step::Drill { feature, .. } => format!("pass {}", self.features[*feature].name),
            Step::Release { variation, .. } => {
                format!("release {}", self.variations[*variation].name())
            }
        }
    }

    /// Runs one placing step (fixed, locate, best fit, drill) on the working memory.
    #[inline(always)]
    fn place<const N: usize>(&self, s: &mut Work<N>, step: &Step) -> Result<(), EvalError> {
        let d = &self.derived;
        match step {
            Step::Fixed { part } => {
                s.part[*part] = PoseL::identity();
                s.part_identity[*part] = true;
            }
            Step::Locate {
                part,
                datums,
                targets,
                floats,
                spin_hint,
            } => {
                let [Some(da), Some(db)] = [datums[0], datums[1]] else {
                    return Err(EvalError("locate needs datums A and B".into()));
                };
                let [Some(ta), Some(tb)] = [targets[0], targets[1]] else {
                    return Err(EvalError("locate needs targets A and B".into()));
                };
                // The datum frames read only the z axes and origins (world ones of the
                // targets, the part's own frames of its datums).
                let mut tbd = self.world_datum(s, tb);
                // A match, not `Option::map`: the closure was not inlined (110 instructions
                // per sample with the one below).
                #[allow(clippy::manual_map)]
                let mut tcd = match targets[2] {
                    Some(tc) => Some(self.world_datum(s, tc)),
                    None => None,
                };
                // Floats move the target axes within the clearance (equivalent to moving
                // the part's datum the other way).
                for (k, fl) in floats.iter().enumerate() {
                    let Some(fl) = fl else { continue };
                    let (feature, target) = match (k, targets[2], tcd.as_mut()) {
                        (1, Some(tc), Some(p)) => (tc, p),
                        _ => (tb, &mut tbd),
                    };
                    let shift = self.float_offset_l(s, fl, feature);
                    target.t = add3(&target.t, &shift);
                }
                let target = drf_l(
                    &self.world_datum(s, ta),
                    &tbd,
                    tcd.as_ref(),
                    false,
                    spin_hint.as_ref(),
                )?;
                #[allow(clippy::manual_map)]
                let dc = match datums[2] {
                    Some(dc) => Some(self.own_datum(s, dc)),
                    None => None,
                };
                let mine = drf_l(
                    &self.own_datum(s, da),
                    &self.own_datum(s, db),
                    dc.as_ref(),
                    true,
                    spin_hint.as_ref(),
                )?;
                s.part[*part] = target.mul(&mine.inverse());
                s.part_identity[*part] = false;
            }
            Step::BestFit { part, pairs, line } => {
                s.pairs.clear();
                for &(pf, tf) in pairs {
                    let host = &s.part[self.features[tf].part];
                    let w = add3(&mat_vec(&host.r, &s.frame[tf].t), &host.t);
                    s.pairs.push((s.frame[pf].t, w));
                }
                s.part[*part] = best_fit_l(&s.pairs, *line, &mut s.pts_a, &mut s.pts_b)?;
                s.part_identity[*part] = false;
            }
            Step::Drill {
                feature,
                through,
                process,
            } => {
                // The tool's world pose in the host part: host^-1 (part of tool) tool frame,
                // column by column (only the columns read: all of them with a process
                // deviation, which reads the whole frame); each column and the translation
                // read only the tool's own, so this holds even for a feature drilled through
                // itself.
                let host = self.features[*feature].part;
                let inv = (!s.part_identity[host]).then(|| s.part[host].inverse());
                let cols = d.frame_cols[*feature];
                for j in 0..3 {
                    if cols.has(j) {
                        let w = self.world_col(s, *through, j);
                        let c = match &inv {
                            Some(inv) => mat_vec(&inv.r, &w),
                            None => w,
                        };
                        set_column(&mut s.frame[*feature].r, j, &c);
                    }
                }
                let w = self.world_t(s, *through);
                let mut t = match &inv {
                    Some(inv) => add3(&mat_vec(&inv.r, &w), &inv.t),
                    None => w,
                };
                if let Some([ix, iy]) = process {
                    let shift = [s.values[*ix], s.values[*iy], L::splat(0.0)];
                    t = add3(&mat_vec(&s.frame[*feature].r, &shift), &t);
                }
                s.frame[*feature].t = t;
            }
            // A release is run by the step loop (and never replayed).
            Step::Release { .. } => {}
        }
        Ok(())
    }

    /// Feature `i` as a target datum: its world z axis and origin. (Methods rather than closures
    /// here and below: a closure the compiler does not inline is compiled without the kernel's
    /// AVX2.)
    #[inline(always)]
    fn world_datum<const N: usize>(&self, s: &Work<N>, i: usize) -> Datum<N> {
        Datum {
            z: self.world_col(s, i, 2),
            t: self.world_t(s, i),
            kind: self.features[i].kind,
        }
    }

    /// Feature `i` as a datum of the part being located: its own frame's z axis and origin.
    #[inline(always)]
    fn own_datum<const N: usize>(&self, s: &Work<N>, i: usize) -> Datum<N> {
        Datum {
            z: column(&s.frame[i].r, 2),
            t: s.frame[i].t,
            kind: self.features[i].kind,
        }
    }

    /// Column `j` of the world rotation of feature `i` with the current part poses: the part's
    /// rotation times the frame's column `j` (column `j` of [`PoseL::mul`]'s product, the same
    /// operations).
    #[inline(always)]
    fn world_col<const N: usize>(&self, s: &Work<N>, i: usize, j: usize) -> V3<N> {
        let p = self.features[i].part;
        let c = column(&s.frame[i].r, j);
        if s.part_identity[p] {
            c
        } else {
            mat_vec(&s.part[p].r, &c)
        }
    }

    /// The world rotation of feature `i` (all three columns).
    #[inline(always)]
    fn world_r<const N: usize>(&self, s: &Work<N>, i: usize) -> M3<N> {
        let p = self.features[i].part;
        if s.part_identity[p] {
            s.frame[i].r
        } else {
            mat_mul(&s.part[p].r, &s.frame[i].r)
        }
    }

    /// World position of feature `i`'s origin with the current part poses, m.
    #[inline(always)]
    fn world_t<const N: usize>(&self, s: &Work<N>, i: usize) -> V3<N> {
        let p = self.features[i].part;
        if s.part_identity[p] {
            s.frame[i].t
        } else {
            add3(&mat_vec(&s.part[p].r, &s.frame[i].t), &s.part[p].t)
        }
    }

    /// The float of a float slot as a shift of the target feature `target`, assembly
    /// coordinates, m.
    /// A hole/pin float lies in the plane normal to the target axis; a slot float lies across the
    /// slot, whose direction is taken from the part's own (nominally identity) frame: the error
    /// of that is the float times the part's orientation error, below 1e-7 m for 0.1 mm of float
    /// and 1 mrad.
    #[inline(always)]
    fn float_offset_l<const N: usize>(&self, s: &Work<N>, fl: &FloatSlot, target: usize) -> V3<N> {
        let zero = L::splat(0.0);
        match fl.kind {
            FloatKind::Disc {
                hole,
                pin,
                fastener,
            } => {
                let r = match fastener {
                    Some(d) => 0.5 * ((s.size[hole] - d) + (s.size[pin] - d)),
                    None => 0.5 * (s.size[hole] - s.size[pin]),
                }
                .max(0.0);
                let u1 = s.float[fl.first_slot];
                let u2 = s.float[fl.first_slot + 1];
                let rad = r * u1.sqrt();
                let (sn, cs) = sin_cos_turns(u2);
                mat_vec(&self.world_r(s, target), &[rad * cs, rad * sn, zero])
            }
            FloatKind::Slot { slot, pin } => {
                let half = (0.5 * (s.size[slot] - s.size[pin])).max(0.0);
                let u = s.float[fl.first_slot];
                mat_vec(&s.frame[slot].r, &[zero, half * (2.0 * u - 1.0), zero])
            }
        }
    }

    /// The track misalignment offset at full stroke of measure `k`: computed by the first
    /// measure of its tracks, track and stroke and kept for the others
    /// ([`Derived::delta_slot`](super::model::Derived)), m.
    #[inline(always)]
    fn delta_at_stroke<const N: usize>(
        &self,
        s: &mut Work<N>,
        k: usize,
        tracks: &[usize],
        which: usize,
        reference: TrackReference,
        stroke: f64,
    ) -> Result<L<N>, EvalError> {
        match self.derived.delta_slot.get(k).copied().flatten() {
            Some((slot, false)) => Ok(s.delta[slot]),
            Some((slot, true)) => {
                let d1 = track_delta_l(&s.world, tracks, which, reference, stroke)?;
                s.delta[slot] = d1;
                Ok(d1)
            }
            None => track_delta_l(&s.world, tracks, which, reference, stroke),
        }
    }

    /// Roller-to-track misfit along `normal`, m (the pretension's position term).
    #[inline(always)]
    fn misfit_l<const N: usize>(
        &self,
        s: &Work<N>,
        roller: usize,
        track: usize,
        normal: &Vector3<f64>,
    ) -> L<N> {
        dot3c(&sub3(&s.world[roller].t, &s.world[track].t), &arr(normal))
    }

    /// Measure `k`.
    #[inline(always)]
    fn measure_l<const N: usize>(&self, s: &mut Work<N>, k: usize) -> Result<L<N>, EvalError> {
        Ok(match &self.measures[k].kind {
            MeasureKind::Distance {
                from,
                to,
                direction,
            } => dot3c(&sub3(&s.world[*to].t, &s.world[*from].t), &arr(direction)),
            MeasureKind::Angle { from, to, about } => {
                let a = column(&s.world[*from].r, 2);
                let b = column(&s.world[*to].r, 2);
                dot3c(&cross3(&a, &b), &arr(about)).zip(dot3(&a, &b), f64::atan2)
            }
            MeasureKind::Clearance { outer, inner } => s.size[*outer] - s.size[*inner],
            MeasureKind::Gap {
                outer,
                inner,
                direction,
            } => {
                let d = dot3c(
                    &sub3(&s.world[*inner].t, &s.world[*outer].t),
                    &arr(direction),
                );
                0.5 * (s.size[*outer] - s.size[*inner]) - d.abs()
            }
            MeasureKind::TrackMisalignment {
                tracks,
                which,
                reference,
                stroke,
                angle,
            } => {
                let d1 = self.delta_at_stroke(s, k, tracks, *which, *reference, *stroke)?;
                if *angle {
                    ((d1 - track_delta_l(&s.world, tracks, *which, *reference, 0.0)?) / *stroke)
                        .map(f64::atan)
                } else {
                    d1
                }
            }
            MeasureKind::TrackAngle { track, normal } => {
                let x = column(&s.world[*track].r, 0);
                dot3c(&x, &arr(normal)).map(|c| c.clamp(-1.0, 1.0).asin())
            }
            MeasureKind::Variation { variation } => s.variation[*variation],
            MeasureKind::Stack { terms } => {
                let mut sum = L::splat(0.0);
                for t in terms {
                    let v = match t.of {
                        StackSource::Variation(v) => s.variation[v],
                        StackSource::Measure(m) => s.out[m],
                    };
                    sum = if t.sign < 0.0 { sum - v } else { sum + v };
                }
                sum
            }
            MeasureKind::AssemblingDiameter {
                roller,
                track,
                normal,
            } => s.size[*track] - 2.0 * self.misfit_l(s, *roller, *track, normal).abs(),
            MeasureKind::Interference {
                roller,
                track,
                normal,
            } => {
                s.size[*roller]
                    - (s.size[*track] - 2.0 * self.misfit_l(s, *roller, *track, normal).abs())
            }
        })
    }
}

/// Offset of track `which` from the reference of the others (`reference`, see
/// `geometry/measure.rs`), the tracks followed along their x axes (world column 0) to station
/// `st`, m; oriented with the first track's normal (world column 2). Inlined: a function of its
/// own is compiled without the kernel's AVX2 (two lanes per instruction), which cost about 220
/// instructions per sample.
#[inline(always)]
fn track_delta_l<const N: usize>(
    world: &[PoseL<N>],
    tracks: &[usize],
    which: usize,
    reference: TrackReference,
    st: f64,
) -> Result<L<N>, EvalError> {
    let at = |k: usize| {
        let w = &world[tracks[k]];
        add3(&w.t, &scale3c(&column(&w.r, 0), st))
    };
    let nz = column(&world[tracks[0]].r, 2);
    let p = at(which);
    let others = (0..tracks.len()).filter(|&k| k != which);
    let n_others = tracks.len() - 1;
    if reference == TrackReference::Plane3 {
        // Exactly three others, in track order.
        let mut o = [0; 3];
        for (slot, k) in o.iter_mut().zip(others) {
            *slot = k;
        }
        let (point, normal) = plane_through_l(&at(o[0]), &at(o[1]), &at(o[2]))?;
        // Orient the plane normal with the first track's normal.
        let flip = dot3(&normal, &nz).0.map(|c| c < 0.0);
        let sign = select(flip, L::splat(-1.0), L::splat(1.0));
        return Ok(sign * dot3(&normal, &sub3(&p, &point)));
    }
    if reference == TrackReference::Line && n_others == 2 {
        // The line through the two others.
        let mut o = [0; 2];
        for (slot, k) in o.iter_mut().zip(others) {
            *slot = k;
        }
        let a = at(o[0]);
        return offset_across_line_l(&p, &a, &sub3(&at(o[1]), &a), &nz);
    }
    // Four or more others: the centroid and scatter matrix in lanes (the sums of
    // `geometry::centroid_scatter`, in track order), the fitted direction per lane.
    let zero = L::splat(0.0);
    let mut sum = [zero; 3];
    for k in others.clone() {
        sum = add3(&sum, &at(k));
    }
    let c = div3(&sum, L::splat(n_others as f64));
    let mut sc = [[zero; 3]; 3];
    for k in others {
        let d = sub3(&at(k), &c);
        for r in 0..3 {
            for q in 0..3 {
                sc[r][q] += d[r] * d[q];
            }
        }
    }
    let mut dir = [zero; 3];
    for i in 0..N {
        let m = Matrix3::from_fn(|r, q| sc[r][q].0[i]);
        let v = if reference == TrackReference::Line {
            crate::geometry::fitted_line_direction(&m)
        } else {
            crate::geometry::fitted_plane_normal(&m)
        }
        .map_err(|e| EvalError(e.to_string()))?;
        for r in 0..3 {
            dir[r].0[i] = v[r];
        }
    }
    if reference == TrackReference::Line {
        return offset_across_line_l(&p, &c, &dir, &nz);
    }
    let flip = dot3(&dir, &nz).0.map(|x| x < 0.0);
    let sign = select(flip, L::splat(-1.0), L::splat(1.0));
    Ok(sign * dot3(&dir, &sub3(&p, &c)))
}

/// Offset of `p` from the line through `a` along `dir`, along `up` made perpendicular to the line
/// (normalised), per lane, m: [`crate::geometry::offset_across_line`] in lanes (which gives the
/// error when a lane's direction is zero or `up` lies along the line).
#[inline(always)]
fn offset_across_line_l<const N: usize>(
    p: &V3<N>,
    a: &V3<N>,
    dir: &V3<N>,
    up: &V3<N>,
) -> Result<L<N>, EvalError> {
    let uu = norm_sq3(dir);
    let ud = dot3(up, dir);
    let m = sub3(up, &scale3(dir, ud / uu));
    let mm = norm_sq3(&m);
    let cos = ud.abs() / (uu.sqrt() * norm_sq3(up).sqrt());
    let bad: [bool; N] = std::array::from_fn(|i| {
        let (uu, mm, cos) = (uu.0[i], mm.0[i], cos.0[i]);
        uu.is_nan()
            || uu <= 0.0
            || uu.is_infinite()
            || mm.is_nan()
            || mm <= 0.0
            || cos >= 1.0 - 1e-12
    });
    if bad.iter().any(|&b| b) {
        for i in 0..N {
            if let Err(e) = crate::geometry::offset_across_line(
                &lane3(p, i),
                &lane3(a, i),
                &lane3(dir, i),
                &lane3(up, i),
            ) {
                return Err(EvalError(e.to_string()));
            }
        }
        return Err(EvalError("reference line rejected".into()));
    }
    Ok(dot3(&m, &sub3(p, a)) / mm.sqrt())
}

/// The plane through three points per lane: (centroid, unit normal), exactly as
/// [`crate::geometry::Plane::through_points`] computes it (which also gives the error when a
/// lane's points are not finite or are collinear).
#[inline(always)]
fn plane_through_l<const N: usize>(
    a: &V3<N>,
    b: &V3<N>,
    c: &V3<N>,
) -> Result<(V3<N>, V3<N>), EvalError> {
    let scalar_error = || {
        for i in 0..N {
            if let Err(e) =
                crate::geometry::Plane::through_points(&lane3(a, i), &lane3(b, i), &lane3(c, i))
            {
                return EvalError(e.to_string());
            }
        }
        EvalError("plane points rejected".into())
    };
    // Any coordinate not finite: x * 0 is NaN exactly for an infinite or NaN x (else a zero),
    // and a NaN stays NaN through the sum. Nine vector operations instead of a scalar test per
    // lane and coordinate, which cost about 100 instructions per sample.
    let mut probe = L::splat(0.0);
    for p in [a, b, c] {
        for x in p {
            probe += *x * 0.0;
        }
    }
    if probe.any(f64::is_nan) {
        return Err(scalar_error());
    }
    let (ab, bc, ca) = (sub3(b, a), sub3(c, b), sub3(a, c));
    let (lab, lbc, lca) = (norm_sq3(&ab), norm_sq3(&bc), norm_sq3(&ca));
    let longest = lab.zip(lbc, f64::max).zip(lca, f64::max);
    let mut cross = [L::splat(0.0); 3];
    let use_bc: [bool; N] = std::array::from_fn(|i| longest.0[i] == lbc.0[i]);
    let use_ca: [bool; N] = std::array::from_fn(|i| !use_bc[i] && longest.0[i] == lca.0[i]);
    let x_bc = cross3(&ab, &super::lanes::neg3(&ca));
    let x_ca = cross3(&bc, &super::lanes::neg3(&ab));
    let x_ab = cross3(&ca, &super::lanes::neg3(&bc));
    for k in 0..3 {
        cross[k] = select(use_bc, x_bc[k], select(use_ca, x_ca[k], x_ab[k]));
    }
    let len = norm_sq3(&cross).sqrt();
    let positive: [bool; N] = std::array::from_fn(|i| longest.0[i] > 0.0);
    let ratio = select(positive, len / longest, L::splat(0.0));
    if ratio.any(|r| r <= crate::geometry::COLLINEAR_LIMIT) {
        return Err(scalar_error());
    }
    let sum = add3(&add3(a, b), c);
    Ok((div3(&sum, L::splat(3.0)), div3(&cross, len)))
}

/// Where the axis of `f` pierces the plane through `pa` with unit normal `z`, per lane, m.
/// (A function rather than a closure of [`drf_l`]: the closure was not inlined, so it ran
/// without the kernel's AVX2, and its calls cost about twice its arithmetic.)
#[inline(always)]
fn pierce_l<const N: usize>(f: &Datum<N>, z: &V3<N>, pa: &V3<N>) -> Result<V3<N>, EvalError> {
    let d = f.z;
    let cos = dot3(&d, z);
    if cos.any(|c| c.abs() < 1e-6) {
        return Err(parallel_axis());
    }
    let t = dot3(&sub3(pa, &f.t), z) / cos;
    Ok(add3(&f.t, &scale3(&d, t)))
}

/// The error of a datum axis in the primary datum plane.
#[cold]
fn parallel_axis() -> EvalError {
    EvalError("datum axis is parallel to the primary datum plane".into())
}

/// A datum reference frame built from a feature triple (A, B, C), per lane.
#[inline(always)]
fn drf_l<const N: usize>(
    a: &Datum<N>,
    b: &Datum<N>,
    c: Option<&Datum<N>>,
    flip_planes: bool,
    spin_hint: Option<&[f64; 3]>,
) -> Result<PoseL<N>, EvalError> {
    let sgn = |k: FeatureKind| {
        if flip_planes && k.is_plane() {
            -1.0
        } else {
            1.0
        }
    };
    let z = scale3c(&a.z, sgn(a.kind));
    let pa = a.t;
    let proj = |v: V3<N>| sub3(&v, &scale3(&z, dot3(&z, &v)));
    let (origin, x) = if b.kind.is_axis() {
        let o = pierce_l(b, &z, &pa)?;
        let c = match (c, spin_hint) {
            (Some(c), _) => c,
            // A part symmetric about B: the rotation about A is fixed by the hint.
            (None, Some(h)) => return finish_drf(z, o, proj(splat3(h))),
            (None, None) => {
                return Err(EvalError(
                    "a datum axis B needs a tertiary datum C to fix rotation".into(),
                ));
            }
        };
        let x = if c.kind.is_axis() {
            proj(sub3(&pierce_l(c, &z, &pa)?, &o))
        } else {
            proj(scale3c(&c.z, sgn(c.kind)))
        };
        (o, x)
    } else {
        let nb = scale3c(&b.z, sgn(b.kind));
        let x = proj(nb);
        let origin = match c {
            Some(c) if c.kind.is_plane() => {
                let nc = scale3c(&c.z, sgn(c.kind));
                // The point on the three planes n_i . p = d_i by Cramer's rule, in lanes:
                // p = (d_a (nb x nc) + d_b (nc x z) + d_c (z x nb)) / (z . (nb x nc)).
                let (bc, cz, zb) = (cross3(&nb, &nc), cross3(&nc, &z), cross3(&z, &nb));
                let det = dot3(&z, &bc);
                if det.any(|d| d.abs() < 1e-9) {
                    return Err(EvalError(
                        "datum planes A, B, C do not meet in a point".into(),
                    ));
                }
                let (da, db, dc) = (dot3(&z, &pa), dot3(&nb, &b.t), dot3(&nc, &c.t));
                let sum = add3(&add3(&scale3(&bc, da), &scale3(&cz, db)), &scale3(&zb, dc));
                div3(&sum, det)
            }
            Some(c) => pierce_l(c, &z, &pa)?,
            None => {
                // Origin: B's point moved onto plane A.
                sub3(&b.t, &scale3(&z, dot3(&z, &sub3(&b.t, &pa))))
            }
        };
        (origin, x)
    };
    finish_drf(z, origin, x)
}

/// The datum frame of axis `z`, origin and an x direction not yet unit length.
#[inline(always)]
fn finish_drf<const N: usize>(z: V3<N>, origin: V3<N>, x: V3<N>) -> Result<PoseL<N>, EvalError> {
    let n = norm_sq3(&x).sqrt();
    if n.any(|n| n < 1e-9) {
        return Err(EvalError(
            "datum B (or C) is parallel to A: rotation about A is not fixed".into(),
        ));
    }
    let x = div3(&x, n);
    let y = cross3(&z, &x);
    // x, y, z are orthonormal by construction.
    Ok(PoseL {
        r: [[x[0], y[0], z[0]], [x[1], y[1], z[1]], [x[2], y[2], z[2]]],
        t: origin,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::assembly::lanes::Cols;
    use rand::SeedableRng;
    use rand::rngs::ChaCha8Rng;

    fn flap() -> Assembly {
        let path =
            std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("assemblies/fowler_flap.toml");
        crate::input::load(&path)
            .expect("shipped assembly")
            .assembly
            .expect("tolerance model")
    }

    /// Sets every rotation column outside `cols` to NaN.
    fn poison<const N: usize>(p: &mut PoseL<N>, cols: Cols) {
        for j in (0..3).filter(|&j| !cols.has(j)) {
            set_column(&mut p.r, j, &[L::splat(f64::NAN); 3]);
        }
    }

    #[test]
    fn the_columns_the_plan_skips_are_never_read() {
        // The kernel leaves the columns of a frame or world pose that nothing reads stale. Make
        // them NaN before each pass: a read would turn a result NaN or fail the pass. The
        // reference is the same pass on fresh memory (whose every column is finite), for the
        // flap with its deviations as drawn and blown up 30 times (the exact Rodrigues branch).
        let asm = flap();
        let d = &asm.derived;
        let mut rng = ChaCha8Rng::seed_from_u64(11);
        let mut scratch = asm.scratch();
        let mut poisoned = asm.work::<4>();
        let mut checked = 0;
        for pass in 0..60 {
            let scale = if pass % 2 == 0 { 1.0 } else { 30.0 };
            let mut fresh = asm.work::<4>();
            for lane in 0..4 {
                asm.draw(&mut rng, &mut scratch);
                for (k, input) in asm.inputs.iter().enumerate() {
                    let mean = input.dist.mean();
                    let v = match input.effect {
                        crate::assembly::model::Effect::Float { .. } => scratch.values[k],
                        _ => mean + (scratch.values[k] - mean) * scale,
                    };
                    fresh.values[k].0[lane] = v;
                }
            }
            poisoned.values.clone_from(&fresh.values);
            for (i, &cols) in d.frame_cols.iter().enumerate() {
                poison(&mut poisoned.frame[i], cols);
            }
            for (i, w) in poisoned.world.iter_mut().enumerate() {
                let cols = d
                    .measured
                    .iter()
                    .find(|m| m.0 == i)
                    .map_or(Cols::NONE, |m| m.1);
                poison(w, cols);
            }
            let (a, b) = (asm.eval_lanes(&mut fresh), asm.eval_lanes(&mut poisoned));
            assert_eq!(a, b, "pass {pass}");
            if a.is_ok() {
                checked += 1;
                for (k, (x, y)) in fresh.out.iter().zip(&poisoned.out).enumerate() {
                    assert_eq!(x.0.map(f64::to_bits), y.0.map(f64::to_bits), "measure {k}");
                    assert!(x.all(f64::is_finite), "measure {k} of pass {pass}");
                }
            }
        }
        assert!(checked >= 50, "{checked} passes succeeded");
    }

    #[test]
    fn the_plane_through_three_points_matches_the_geometry_plane() {
        // Closed form: the plane through (0,0,0), (2,0,0), (0,1,0) has normal +z (right-handed
        // order) and centroid (2/3, 1/3, 0); lanes 1-3 are collinear, non-finite and repeated
        // points, which Plane::through_points rejects.
        let p = |v: [[f64; 3]; 4]| -> V3<4> {
            [0, 1, 2].map(|k| L([v[0][k], v[1][k], v[2][k], v[3][k]]))
        };
        let a = p([[0.0; 3]; 4]);
        let good_b = p([[2.0, 0.0, 0.0]; 4]);
        let good_c = p([[0.0, 1.0, 0.0]; 4]);
        let (point, normal) = plane_through_l(&a, &good_b, &good_c).expect("a triangle");
        for lane in 0..4 {
            assert_eq!(lane3(&normal, lane), Vector3::new(0.0, 0.0, 1.0));
            let want = Vector3::new(2.0 / 3.0, 1.0 / 3.0, 0.0);
            assert!((lane3(&point, lane) - want).norm() < 1e-15);
        }
        let c = p([
            [0.0, 1.0, 0.0],
            [4.0, 0.0, 0.0],
            [0.0, f64::INFINITY, 0.0],
            [0.0, 1.0, 0.0],
        ]);
        let b = p([
            [2.0, 0.0, 0.0],
            [2.0, 0.0, 0.0],
            [2.0, 0.0, 0.0],
            [0.0, 0.0, 0.0],
        ]);
        for bad in 1..4 {
            // Only lane `bad` degenerate: the pass fails with that lane's scalar error.
            let mut cb = good_c;
            let mut bb = good_b;
            for k in 0..3 {
                cb[k].0[bad] = c[k].0[bad];
                bb[k].0[bad] = b[k].0[bad];
            }
            let err = plane_through_l(&a, &bb, &cb).expect_err("a degenerate lane");
            let scalar = crate::geometry::Plane::through_points(
                &lane3(&a, bad),
                &lane3(&bb, bad),
                &lane3(&cb, bad),
            )
            .expect_err("rejected alone");
            assert_eq!(err.0, scalar.to_string(), "lane {bad}");
        }
    }
}
