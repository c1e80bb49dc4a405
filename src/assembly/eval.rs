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

use nalgebra::{Matrix3, Vector3};

use super::fit_lanes::best_fit_l;
use super::lanes::{
    L, M3, PoseL, V3, add3, column, cpose_mul, cross3, div3, dot3, dot3c, exp_so3, mat_vec,
    norm_sq3, scale3, select, sin_cos_turns, splat3, sub3,
};
use super::model::{
    Assembly, Effect, EvalError, FeatureKind, FloatKind, FloatSlot, MeasureKind, Step, Variation,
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
    variation: Vec<L<N>>,
    float: Vec<L<N>>,
    /// Best-fit point pairs of all lanes, and one lane's points for the fit.
    pairs: Vec<(V3<N>, V3<N>)>,
    pts_a: Vec<Vector3<f64>>,
    pts_b: Vec<Vector3<f64>>,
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
        Work {
            values: vec![L::splat(0.0); self.inputs.len()],
            out: vec![L::splat(0.0); self.measures.len()],
            dev: vec![[L::splat(0.0); 6]; nf],
            size: vec![L::splat(0.0); nf],
            frame: frames.clone(),
            part: vec![PoseL::identity(); self.parts.len()],
            part_identity: vec![true; self.parts.len()],
            world: frames,
            variation: vec![L::splat(0.0); self.variations.len()],
            float: vec![L::splat(0.5); self.float_slots],
            pairs: Vec::with_capacity(8),
            pts_a: Vec::with_capacity(8),
            pts_b: Vec::with_capacity(8),
        }
    }

    /// Evaluates every measure for the `N` samples whose inputs are in `s.values`, into `s.out`.
    #[inline(always)]
    pub(crate) fn eval_lanes<const N: usize>(&self, s: &mut Work<N>) -> Result<(), EvalError> {
        let d = &self.derived;
        for (z, &x) in s.size.iter_mut().zip(&d.sizes) {
            *z = L::splat(x);
        }
        for (z, &x) in s.variation.iter_mut().zip(&d.variations) {
            *z = L::splat(x);
        }
        // A part not yet placed sits at its drawn position (its jig).
        for (p, id) in s.part.iter_mut().zip(s.part_identity.iter_mut()) {
            *p = PoseL::identity();
            *id = true;
        }
        for &(i, _) in &d.deviated {
            s.dev[i] = [L::splat(0.0); 6];
        }
        for &i in &d.reset {
            s.frame[i] = PoseL::splat(&d.frames[i]);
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
        for &(i, rotates) in &d.deviated {
            let f = &d.frames[i];
            let dv = s.dev[i];
            let t = [dv[3], dv[4], dv[5]];
            s.frame[i] = if rotates {
                let r = exp_so3(&[dv[0], dv[1], dv[2]]);
                cpose_mul(f, &PoseL { r, t })
            } else {
                // A pure translation in the feature frame: f * (I, t) = (R, R t + p).
                let rt = super::lanes::cmat_vec(&f.r, &t);
                PoseL {
                    r: [splat3(&f.r[0]), splat3(&f.r[1]), splat3(&f.r[2])],
                    t: [rt[0] + f.t[0], rt[1] + f.t[1], rt[2] + f.t[2]],
                }
            };
        }
        // Twist: a feature at nominal station y along the axis turns by rate * y about the axis.
        for (vi, members) in &d.twist_members {
            let Variation::Twist { origin, axis, .. } = &self.variations[*vi] else {
                continue;
            };
            let (origin, axis) = (splat3::<N>(&arr(origin)), arr(axis));
            let rate = s.variation[*vi];
            if rate.all(|r| r == 0.0) {
                continue;
            }
            let still: [bool; N] = rate.0.map(|r| r == 0.0);
            for &(i, station) in members {
                let a = rate * station;
                let r = exp_so3(&[a * axis[0], a * axis[1], a * axis[2]]);
                let f = s.frame[i];
                let moved = PoseL {
                    r: super::lanes::mat_mul(&r, &f.r),
                    t: add3(&origin, &mat_vec(&r, &sub3(&f.t, &origin))),
                };
                s.frame[i] = if still.iter().any(|&z| z) {
                    PoseL::select(still, &f, &moved)
                } else {
                    moved
                };
            }
        }
        for step in &self.steps {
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
                } => {
                    let fk = |i: usize| self.features[i].kind;
                    let [Some(da), Some(db)] = [datums[0], datums[1]] else {
                        return Err(EvalError("locate needs datums A and B".into()));
                    };
                    let [Some(ta), Some(tb)] = [targets[0], targets[1]] else {
                        return Err(EvalError("locate needs targets A and B".into()));
                    };
                    let mut tbw = self.world_l(s, tb);
                    let mut tcw = targets[2].map(|t| self.world_l(s, t));
                    // Floats move the target axes within the clearance (equivalent to moving
                    // the part's datum the other way).
                    for (k, fl) in floats.iter().enumerate() {
                        let Some(fl) = fl else { continue };
                        let target_pose = if k == 0 {
                            &mut tbw
                        } else {
                            tcw.as_mut().unwrap_or(&mut tbw)
                        };
                        let shift = self.float_offset_l(s, fl, &target_pose.r);
                        target_pose.t = add3(&target_pose.t, &shift);
                    }
                    let taw = self.world_l(s, ta);
                    let target = drf_l(
                        (&taw, fk(ta)),
                        (&tbw, fk(tb)),
                        targets[2].zip(tcw.as_ref()).map(|(t, p)| (p, fk(t))),
                        false,
                    )?;
                    let mine = drf_l(
                        (&s.frame[da], fk(da)),
                        (&s.frame[db], fk(db)),
                        datums[2].map(|d| (&s.frame[d], fk(d))),
                        true,
                    )?;
                    s.part[*part] = target.mul(&mine.inverse());
                    s.part_identity[*part] = false;
                }
                Step::BestFit { part, pairs } => {
                    s.pairs.clear();
                    for &(pf, tf) in pairs {
                        let host = &s.part[self.features[tf].part];
                        let w = add3(&mat_vec(&host.r, &s.frame[tf].t), &host.t);
                        s.pairs.push((s.frame[pf].t, w));
                    }
                    s.part[*part] = best_fit_l(&s.pairs, &mut s.pts_a, &mut s.pts_b)?;
                    s.part_identity[*part] = false;
                }
                Step::Drill {
                    feature,
                    through,
                    process,
                } => {
                    let tool_world = self.world_l(s, *through);
                    let host = self.features[*feature].part;
                    let mut local = if s.part_identity[host] {
                        tool_world
                    } else {
                        s.part[host].inverse().mul(&tool_world)
                    };
                    if let Some([ix, iy]) = process {
                        let shift = [s.values[*ix], s.values[*iy], L::splat(0.0)];
                        local.t = add3(&mat_vec(&local.r, &shift), &local.t);
                    }
                    s.frame[*feature] = local;
                }
            }
        }
        for &i in &d.measured {
            s.world[i] = self.world_l(s, i);
        }
        for k in 0..self.measures.len() {
            s.out[k] = self.measure_l(s, &self.measures[k].kind)?;
        }
        Ok(())
    }

    /// World pose of feature `i` with the current part poses.
    #[inline(always)]
    fn world_l<const N: usize>(&self, s: &Work<N>, i: usize) -> PoseL<N> {
        let p = self.features[i].part;
        if s.part_identity[p] {
            s.frame[i]
        } else {
            s.part[p].mul(&s.frame[i])
        }
    }

    /// The float of a float slot as a shift of the target feature, assembly coordinates, m.
    /// A hole/pin float lies in the plane normal to the target axis; a slot float lies across the
    /// slot, whose direction is taken from the part's own (nominally identity) frame: the error
    /// of that is the float times the part's orientation error, below 1e-7 m for 0.1 mm of float
    /// and 1 mrad.
    #[inline(always)]
    fn float_offset_l<const N: usize>(
        &self,
        s: &Work<N>,
        fl: &FloatSlot,
        target_rot: &M3<N>,
    ) -> V3<N> {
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
                mat_vec(target_rot, &[rad * cs, rad * sn, zero])
            }
            FloatKind::Slot { slot, pin } => {
                let half = (0.5 * (s.size[slot] - s.size[pin])).max(0.0);
                let u = s.float[fl.first_slot];
                mat_vec(&s.frame[slot].r, &[zero, half * (2.0 * u - 1.0), zero])
            }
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

    #[inline(always)]
    fn measure_l<const N: usize>(
        &self,
        s: &Work<N>,
        kind: &MeasureKind,
    ) -> Result<L<N>, EvalError> {
        Ok(match kind {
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
                stroke,
                angle,
            } => {
                let delta = |st: f64| -> Result<L<N>, EvalError> {
                    let pts: [V3<N>; 4] = tracks.map(|t| {
                        let w = &s.world[t];
                        add3(&w.t, &scale3c(&column(&w.r, 0), st))
                    });
                    let others = match which {
                        0 => [1, 2, 3],
                        1 => [0, 2, 3],
                        2 => [0, 1, 3],
                        _ => [0, 1, 2],
                    };
                    let (point, normal) =
                        plane_through_l(&pts[others[0]], &pts[others[1]], &pts[others[2]])?;
                    // Orient the plane normal with the first track's normal.
                    let nz = column(&s.world[tracks[0]].r, 2);
                    let flip = dot3(&normal, &nz).0.map(|c| c < 0.0);
                    let sign = select(flip, L::splat(-1.0), L::splat(1.0));
                    Ok(sign * dot3(&normal, &sub3(&pts[*which], &point)))
                };
                let d1 = delta(*stroke)?;
                if *angle {
                    ((d1 - delta(0.0)?) / *stroke).map(f64::atan)
                } else {
                    d1
                }
            }
            MeasureKind::TrackAngle { track, normal } => {
                let x = column(&s.world[*track].r, 0);
                dot3c(&x, &arr(normal)).map(|c| c.clamp(-1.0, 1.0).asin())
            }
            MeasureKind::Variation { variation } => s.variation[*variation],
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
    if [a, b, c]
        .iter()
        .any(|p| p.iter().any(|x| x.any(|v| !v.is_finite())))
    {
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
    let ratio: [f64; N] = std::array::from_fn(|i| {
        if longest.0[i] > 0.0 {
            len.0[i] / longest.0[i]
        } else {
            0.0
        }
    });
    if ratio.iter().any(|&r| r <= crate::geometry::COLLINEAR_LIMIT) {
        return Err(scalar_error());
    }
    let sum = add3(&add3(a, b), c);
    Ok((div3(&sum, L::splat(3.0)), div3(&cross, len)))
}

/// A datum reference frame built from a feature triple (A, B, C), per lane.
#[inline(always)]
fn drf_l<const N: usize>(
    a: (&PoseL<N>, FeatureKind),
    b: (&PoseL<N>, FeatureKind),
    c: Option<(&PoseL<N>, FeatureKind)>,
    flip_planes: bool,
) -> Result<PoseL<N>, EvalError> {
    let sgn = |k: FeatureKind| {
        if flip_planes && k.is_plane() {
            -1.0
        } else {
            1.0
        }
    };
    let z = scale3c(&column(&a.0.r, 2), sgn(a.1));
    let pa = a.0.t;
    let proj = |v: V3<N>| sub3(&v, &scale3(&z, dot3(&z, &v)));
    let pierce = |f: &PoseL<N>| -> Result<V3<N>, EvalError> {
        let d = column(&f.r, 2);
        let cos = dot3(&d, &z);
        if cos.any(|c| c.abs() < 1e-6) {
            return Err(EvalError(
                "datum axis is parallel to the primary datum plane".into(),
            ));
        }
        let t = dot3(&sub3(&pa, &f.t), &z) / cos;
        Ok(add3(&f.t, &scale3(&d, t)))
    };
    let (origin, x) = if b.1.is_axis() {
        let o = pierce(b.0)?;
        let c = c.ok_or_else(|| {
            EvalError("a datum axis B needs a tertiary datum C to fix rotation".into())
        })?;
        let x = if c.1.is_axis() {
            proj(sub3(&pierce(c.0)?, &o))
        } else {
            proj(scale3c(&column(&c.0.r, 2), sgn(c.1)))
        };
        (o, x)
    } else {
        let nb = scale3c(&column(&b.0.r, 2), sgn(b.1));
        let x = proj(nb);
        let origin = match c {
            Some(c) if c.1.is_plane() => {
                let nc = scale3c(&column(&c.0.r, 2), sgn(c.1));
                let mut o = [L::splat(0.0); 3];
                for i in 0..N {
                    let (zi, nbi, nci) = (lane3(&z, i), lane3(&nb, i), lane3(&nc, i));
                    let m = Matrix3::from_rows(&[zi.transpose(), nbi.transpose(), nci.transpose()]);
                    let rhs = Vector3::new(
                        zi.dot(&lane3(&pa, i)),
                        nbi.dot(&lane3(&b.0.t, i)),
                        nci.dot(&lane3(&c.0.t, i)),
                    );
                    let p = m.lu().solve(&rhs).ok_or_else(|| {
                        EvalError("datum planes A, B, C do not meet in a point".into())
                    })?;
                    for k in 0..3 {
                        o[k].0[i] = p[k];
                    }
                }
                o
            }
            Some(c) => pierce(c.0)?,
            None => {
                // Origin: B's point moved onto plane A.
                sub3(&b.0.t, &scale3(&z, dot3(&z, &sub3(&b.0.t, &pa))))
            }
        };
        (origin, x)
    };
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
