//! The lean pass of a dimension chain: a plan with no step and no input on a feature, whose
//! measures are sums of variation sources and earlier measures (a `[[stack]]` file). Such a
//! plan needs none of the kernel's placement: a pass of four samples draws the inputs, adds
//! each to its variation source and sums the chains. The operations are those of
//! [`Assembly::draw4`] and of the kernel (`eval.rs`) on this plan, in the same order, so every
//! row has the bits the general pass gives it; with AVX2 the four generators stay in registers
//! over the whole chunk instead of one pass, and a chain of independent contributors (each
//! source one input, read once, in draw order: [`ChainStream`]) is summed as its inputs are
//! drawn, without storing them.

use super::eval::Work;
#[cfg(target_arch = "x86_64")]
use super::lanerng::avx2::Lanes;
use super::lanerng::{LANES, LaneRng};
use super::lanes::L;
use super::model::{Assembly, MeasureKind, Scratch, StackSource};

impl Assembly {
    /// Whether the plan is a dimension chain alone, which [`Assembly::chain_rows`] evaluates.
    pub fn is_chain(&self) -> bool {
        self.derived.chain
    }

    /// Whether the plan qualifies for [`Assembly::chain_rows`] (for [`Assembly::prepare`]):
    /// the kernel would do nothing but add the inputs to their variation sources and evaluate
    /// the measures, each a sum or a variation source; if so, the measures' flat lists.
    pub(super) fn chain_plan(&mut self) {
        let chain = self.is_chain_plan();
        let d = &mut self.derived;
        d.chain = chain;
        if !chain {
            return;
        }
        for m in &self.measures {
            d.chain_measures.push(match &m.kind {
                MeasureKind::Stack { terms } => {
                    let start = d.chain_terms.len();
                    d.chain_terms
                        .extend(terms.iter().map(|t| (t.sign < 0.0, t.of)));
                    ChainMeasure::Sum(start, d.chain_terms.len())
                }
                MeasureKind::Variation { variation } => ChainMeasure::Source(*variation),
                _ => unreachable!("a chain plan has sums and variation sources only"),
            });
        }
        self.derived.chain_stream = ChainStream::of(self);
    }

    fn is_chain_plan(&self) -> bool {
        let d = &self.derived;
        self.steps.is_empty()
            && d.ops.dev.is_empty()
            && d.ops.size.is_empty()
            && d.ops.float.is_empty()
            && d.bonus.is_empty()
            && d.twist_members.is_empty()
            && d.from_datums.is_empty()
            && d.measured.is_empty()
            && self.measures.iter().all(|m| {
                matches!(
                    m.kind,
                    MeasureKind::Stack { .. } | MeasureKind::Variation { .. }
                )
            })
    }

    /// Draws and evaluates the rows of `out` (one value per measure each, row-major), four
    /// rows per pass from the four streams of `rng`: exactly the rows [`Assembly::draw4`],
    /// [`Assembly::evaluate4`] and [`Scratch::lane_output`] give pass by pass (a last pass of
    /// fewer rows draws all four lanes too). Only for a plan with [`Assembly::is_chain`].
    pub fn chain_rows(&self, rng: &mut LaneRng, scratch: &mut Scratch, out: &mut [f64]) {
        debug_assert!(
            self.derived.chain,
            "chain_rows of a plan that is not a chain"
        );
        #[cfg(target_arch = "x86_64")]
        if std::is_x86_feature_detected!("avx2") {
            // SAFETY: the CPU has AVX2 (checked just above).
            return unsafe { self.chain_rows_avx2(rng, &mut scratch.four, out) };
        }
        self.chain_rows_portable(rng, scratch, out);
    }

    /// [`Assembly::chain_rows`] one [`Assembly::draw4`] per pass.
    pub(super) fn chain_rows_portable(
        &self,
        rng: &mut LaneRng,
        scratch: &mut Scratch,
        out: &mut [f64],
    ) {
        let k = self.measures.len();
        for group in out.chunks_mut(LANES * k) {
            self.draw4(rng, scratch);
            self.chain_sums(&mut scratch.four);
            write_rows(&scratch.four.out, group, k);
        }
    }

    /// [`Assembly::chain_rows`] compiled for AVX2, the generators loaded once for the chunk
    /// (they go through `rng` only to finish a rejected normal lane, another shape or the
    /// correlated inputs, as in [`Assembly::draw4`]).
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    fn chain_rows_avx2(&self, rng: &mut LaneRng, w: &mut Work<4>, out: &mut [f64]) {
        let k = self.measures.len();
        let mut g = Lanes::load(rng);
        if let Some(stream) = &self.derived.chain_stream {
            for group in out.chunks_mut(LANES * k) {
                stream.pass(self, &mut g, rng, &mut w.out);
                write_rows(&w.out, group, k);
            }
            g.store(rng);
            return;
        }
        for group in out.chunks_mut(LANES * k) {
            self.draw4_avx2_with::<true>(&mut g, rng, &mut w.values);
            if !self.correlations.is_empty() {
                g.store(rng);
                self.draw4_correlated(rng, &mut w.values);
                g = Lanes::load(rng);
            }
            self.chain_sums(w);
            write_rows(&w.out, group, k);
        }
        g.store(rng);
    }

    /// The kernel's work on a chain plan (`eval.rs`, `eval_lanes`): each varied source reset
    /// to its nominal, the inputs added in input order, then the measures in order.
    #[inline(always)]
    fn chain_sums<const N: usize>(&self, w: &mut Work<N>) {
        let d = &self.derived;
        for &v in &d.varied {
            w.variation[v] = L::splat(d.variations[v]);
        }
        for &(t, i) in &d.ops.variation {
            w.variation[t] += w.values[i];
        }
        for (j, m) in d.chain_measures.iter().enumerate() {
            w.out[j] = match *m {
                ChainMeasure::Sum(start, end) => {
                    let mut sum = L::splat(0.0);
                    for &(minus, of) in &d.chain_terms[start..end] {
                        let v = match of {
                            StackSource::Variation(v) => w.variation[v],
                            StackSource::Measure(m) => w.out[m],
                        };
                        sum = if minus { sum - v } else { sum + v };
                    }
                    sum
                }
                ChainMeasure::Source(v) => w.variation[v],
            };
        }
    }
}

/// A chain plan whose sums read each drawn input's source once, in draw order, and no
/// source with more than one input, no correlated or dead input and no varied source as a
/// measure of its own (every `[[stack]]` file of independent contributors): each pass sums the
/// chains as the draws come, in registers, with the kernel's operations in the kernel's order
/// (a source is its nominal plus its input, a sum starts from zero and adds or subtracts its
/// terms in order), so the rows have the general pass's bits.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct ChainStream {
    /// Per drawn input, in draw order: its source's nominal, whether its term subtracts, and
    /// the end of the run of `ops` that comes before its term.
    inputs: Vec<(f64, bool, usize)>,
    /// The work between the input terms, in order.
    ops: Vec<StreamOp>,
}

/// A step of a [`ChainStream`] other than an input's term.
#[derive(Debug, Clone, Copy, PartialEq)]
enum StreamOp {
    /// A sum starts from zero.
    Start,
    /// A constant term (a source without an input): subtracted or added, its value.
    Const(bool, f64),
    /// A term reading an earlier measure: subtracted or added, the measure.
    Measure(bool, usize),
    /// The sum is measure `j`.
    End(usize),
    /// Measure `j` is a constant (a source without an input as a measure).
    Set(usize, f64),
}

impl ChainStream {
    /// The stream of a chain plan, if it has one.
    fn of(asm: &Assembly) -> Option<ChainStream> {
        let d = &asm.derived;
        if !asm.correlations.is_empty() || !d.fixed.is_empty() {
            return None;
        }
        // The input of each varied source; one each, and every input adds to a source.
        let mut input_of = vec![None; d.variations.len()];
        for &(t, i) in &d.ops.variation {
            if input_of[t].replace(i).is_some() {
                return None;
            }
        }
        if d.ops.variation.len() != d.drawn.len() {
            return None;
        }
        let mut inputs = Vec::with_capacity(d.drawn.len());
        let mut ops = Vec::new();
        for (j, m) in d.chain_measures.iter().enumerate() {
            match *m {
                ChainMeasure::Sum(start, end) => {
                    ops.push(StreamOp::Start);
                    for &(minus, of) in &d.chain_terms[start..end] {
                        match of {
                            StackSource::Measure(m) => ops.push(StreamOp::Measure(minus, m)),
                            StackSource::Variation(v) => match input_of[v] {
                                None => ops.push(StreamOp::Const(minus, d.variations[v])),
                                // The next input in draw order, or no stream.
                                Some(i) => {
                                    if d.drawn.get(inputs.len()) != Some(&i) {
                                        return None;
                                    }
                                    inputs.push((d.variations[v], minus, ops.len()));
                                }
                            },
                        }
                    }
                    ops.push(StreamOp::End(j));
                }
                ChainMeasure::Source(v) => match input_of[v] {
                    None => ops.push(StreamOp::Set(j, d.variations[v])),
                    Some(_) => return None,
                },
            }
        }
        (inputs.len() == d.drawn.len()).then_some(ChainStream { inputs, ops })
    }

    /// One pass of four rows into `out` (one lane per row, a value per measure), drawn from
    /// `g` as [`Assembly::draw4_avx2_with`] draws them.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    #[inline]
    fn pass(&self, asm: &Assembly, g: &mut Lanes, rng: &mut LaneRng, out: &mut [L<LANES>]) {
        use std::arch::x86_64::{
            __m256d, _mm256_add_pd, _mm256_loadu_pd, _mm256_set1_pd, _mm256_setzero_pd,
            _mm256_storeu_pd, _mm256_sub_pd,
        };
        let add = |sum, minus: bool, v| {
            if minus {
                _mm256_sub_pd(sum, v)
            } else {
                _mm256_add_pd(sum, v)
            }
        };
        let run = |ops: &[StreamOp], sum: &mut __m256d, out: &mut [L<LANES>]| {
            for op in ops {
                match *op {
                    StreamOp::Start => *sum = _mm256_setzero_pd(),
                    StreamOp::Const(minus, c) => *sum = add(*sum, minus, _mm256_set1_pd(c)),
                    StreamOp::Measure(minus, m) => {
                        // SAFETY: a 32-byte load of [f64; 4].
                        let v = unsafe { _mm256_loadu_pd(out[m].0.as_ptr()) };
                        *sum = add(*sum, minus, v);
                    }
                    // SAFETY: a 32-byte store into [f64; 4].
                    StreamOp::End(j) => unsafe { _mm256_storeu_pd(out[j].0.as_mut_ptr(), *sum) },
                    StreamOp::Set(j, c) => out[j] = L::splat(c),
                }
            }
        };
        let mut sum: __m256d = _mm256_setzero_pd();
        // The ops run so far.
        let mut done = 0;
        asm.draw4_avx2_each(
            g,
            rng,
            #[inline(always)]
            |n, _, v| {
                let (nominal, minus, before) = self.inputs[n];
                if before > done {
                    run(&self.ops[done..before], &mut sum, out);
                    done = before;
                }
                sum = add(sum, minus, _mm256_add_pd(_mm256_set1_pd(nominal), v));
            },
        );
        run(&self.ops[done..], &mut sum, out);
    }
}

/// One measure of a chain plan.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) enum ChainMeasure {
    /// The signed sum of the terms `start..end` (`Derived::chain_terms`), from zero.
    Sum(usize, usize),
    /// A variation source's value.
    Source(usize),
}

/// Lane `l` of the measures `out` into row `l` of `group` (`k` values a row; a last group may
/// have fewer than four rows).
#[inline(always)]
fn write_rows(out: &[L<LANES>], group: &mut [f64], k: usize) {
    if k == 1 && group.len() == LANES {
        group.copy_from_slice(&out[0].0);
        return;
    }
    for (lane, row) in group.chunks_exact_mut(k).enumerate() {
        for (o, m) in row.iter_mut().zip(out) {
            *o = m.0[lane];
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;
    use rand::rngs::ChaCha8Rng;

    fn load(text: &str) -> Assembly {
        let path = std::path::Path::new("chain.toml");
        let f = crate::input::parse(path, text.to_string()).expect("valid chain");
        f.assembly.expect("tolerance model")
    }

    /// The rows of the general pass: draw4, evaluate4, lane outputs.
    fn general_rows(asm: &Assembly, rng: &mut LaneRng, rows: usize) -> Vec<f64> {
        let k = asm.measures.len();
        let mut s = asm.scratch();
        let mut out = vec![0.0; rows * k];
        for group in out.chunks_mut(LANES * k) {
            asm.draw4(rng, &mut s);
            asm.evaluate4(&mut s).expect("a chain evaluates");
            for (lane, row) in group.chunks_exact_mut(k).enumerate() {
                for (j, o) in row.iter_mut().enumerate() {
                    *o = s.lane_output(j, lane);
                }
            }
        }
        out
    }

    fn assert_same_rows(asm: &Assembly) {
        assert!(asm.is_chain());
        for (seed, rows) in [(1u64, 256usize), (2, 255), (3, 3), (4, 1), (5, 1000)] {
            let mut a = LaneRng::from_rng(&mut ChaCha8Rng::seed_from_u64(seed));
            let mut b = a.clone();
            let mut c = a.clone();
            let want = general_rows(asm, &mut a, rows);
            let mut got = vec![0.0; want.len()];
            asm.chain_rows(&mut b, &mut asm.scratch(), &mut got);
            let mut portable = vec![0.0; want.len()];
            asm.chain_rows_portable(&mut c, &mut asm.scratch(), &mut portable);
            for (i, ((w, g), p)) in want.iter().zip(&got).zip(&portable).enumerate() {
                assert_eq!(w.to_bits(), g.to_bits(), "seed {seed}, value {i}");
                assert_eq!(
                    w.to_bits(),
                    p.to_bits(),
                    "seed {seed}, value {i} (portable)"
                );
            }
            // The streams end where the general pass leaves them.
            let mut a2 = a.clone();
            assert_eq!(a.next4(), b.next4(), "seed {seed}: stream state");
            assert_eq!(
                a2.next4(),
                c.next4(),
                "seed {seed}: stream state (portable)"
            );
        }
    }

    #[test]
    fn the_shipped_gap_stack_is_a_chain_with_the_general_pass_bits() {
        let path =
            std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("assemblies/gap_stack.toml");
        let asm = crate::input::load(&path)
            .expect("shipped")
            .assembly
            .expect("tolerance model");
        // Independent contributors, each read once: the sums as the draws come.
        assert!(asm.derived.chain_stream.is_some());
        assert_same_rows(&asm);
    }

    #[test]
    fn chains_of_independent_contributors_sum_as_they_draw_with_the_general_pass_bits() {
        // Every shape, constants first, last and alone, stacks reading earlier stacks (one
        // through a subtraction, one stack that is a constant plus another): three outputs a
        // row, all from the stream.
        let asm = load(
            r#"
[assembly]
name = "chain_stream"

[[stack]]
name = "a"
contributors = [
  { name = "c0", nominal = 0.5 },
  { name = "n", nominal = 10, tol = 0.1 },
  { name = "u", nominal = 5, tol = 0.2, dist = "uniform", sign = -1 },
  { name = "t", nominal = 1, tol = 0.05, dist = "triangular" },
  { name = "c", nominal = 2, sign = -1 },
  { name = "p", nominal = 3, plus = 0.2, minus = 0.1, dist = "truncated_normal", sigma_level = 1.5 },
  { name = "l", nominal = 1, tol = 0.05, dist = "lognormal" },
  { name = "c1", nominal = -0.25 },
]

[[stack]]
name = "b"
contributors = [
  { name = "x", nominal = 4, tol = 0.03, sign = -1 },
  { measure = "a", sign = -1 },
  { name = "y", nominal = 1, tol = 0.02 },
]

[[stack]]
name = "k"
contributors = [
  { name = "only", nominal = 7 },
  { measure = "b" },
]
"#,
        );
        assert_eq!(asm.measures.len(), 3);
        assert!(asm.derived.chain_stream.is_some());
        assert_same_rows(&asm);
    }

    #[test]
    fn chains_of_every_shape_correlated_and_nested_give_the_general_pass_bits() {
        // Every distribution a contributor can have (the rejections of the truncated normal
        // and the skewed shapes leave the registers), a correlated pair, a constant, a stack
        // reading another and two outputs a row.
        let asm = load(
            r#"
[assembly]
name = "chain_shapes"

[[stack]]
name = "a"
contributors = [
  { name = "n", nominal = 10, tol = 0.1 },
  { name = "u", nominal = 5, tol = 0.2, dist = "uniform", sign = -1 },
  { name = "t", nominal = 1, tol = 0.05, dist = "triangular" },
  { name = "c", nominal = 2 },
  { name = "p", nominal = 3, plus = 0.2, minus = 0.1, dist = "truncated_normal", sigma_level = 1.5 },
  { name = "l", nominal = 1, tol = 0.05, dist = "lognormal" },
]

[[stack]]
name = "b"
contributors = [
  { measure = "a" },
  { name = "x", nominal = 4, tol = 0.03, sign = -1 },
  { name = "y", nominal = 1, tol = 0.02 },
]

[[correlation]]
inputs = ["b.x", "b.y"]
matrix = [[1.0, 0.6], [0.6, 1.0]]
"#,
        );
        assert_eq!(asm.measures.len(), 2);
        assert!(!asm.correlations.is_empty());
        // Correlated inputs are drawn after the others: no stream, the kernel's sums.
        assert!(asm.derived.chain_stream.is_none());
        assert_same_rows(&asm);
    }

    #[test]
    fn a_plan_with_parts_is_no_chain() {
        let path =
            std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("assemblies/gap_stack_3d.toml");
        let asm = crate::input::load(&path)
            .expect("shipped")
            .assembly
            .expect("tolerance model");
        assert!(!asm.is_chain());
    }
}
