//! Track misalignment for any number of tracks and the best fit of rollers on one line, through
//! the file reader and the assembly kernel, against independent references.
//!
//! Each case is a fixed wing carrying N track paths (each with a profile tolerance, so a sample
//! moves track k by h_k along its normal) and a panel with one roller per track placed by best
//! fit. The misalignment's reference (the line of two others, the best-fit line of others on one
//! line, the plane of three, the best-fit plane of more) is recomputed here from the shifted
//! points by an SVD of the centred point matrix; the kernel's one-sample and four-lane results
//! must agree with it and with each other bit for bit.

use flapstack::assembly::Assembly;
use flapstack::assembly::model::Effect;
use nalgebra::{DMatrix, Vector3};
use rand::SeedableRng;
use rand::rngs::ChaCha8Rng;
use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;
use std::path::Path;

/// The system allocator, counting this thread's allocations (so the per-sample path can be shown
/// to allocate nothing while other tests run on other threads).
struct Counting;

thread_local! {
    static ALLOCATIONS: Cell<usize> = const { Cell::new(0) };
}

fn count() {
    let _ = ALLOCATIONS.try_with(|c| c.set(c.get() + 1));
}

// SAFETY: every call is forwarded unchanged to the system allocator; the counter is a
// thread-local Cell with a const initialiser, which itself never allocates.
unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        count();
        // SAFETY: the caller's contract for `alloc` is passed on as is.
        unsafe { System.alloc(layout) }
    }
    unsafe fn alloc_zeroed(&self, layout: Layout) -> *mut u8 {
        count();
        // SAFETY: as for `alloc`.
        unsafe { System.alloc_zeroed(layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        count();
        // SAFETY: `ptr` came from this allocator, i.e. from `System`, with `layout`.
        unsafe { System.realloc(ptr, layout, new_size) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        // SAFETY: `ptr` came from `System` with `layout`.
        unsafe { System.dealloc(ptr, layout) }
    }
}

#[global_allocator]
static ALLOCATOR: Counting = Counting;

fn allocations() -> usize {
    ALLOCATIONS.with(Cell::get)
}

/// An assembly file: tracks at `pts` (mm), track `which` (1-based) measured over 400 mm.
fn file(pts: &[(f64, f64, f64)], which: usize) -> String {
    let mut t = String::from(
        r#"[assembly]
name = "tracks"
description = "N tracks on a fixed wing, a panel on one roller per track"

[[part]]
name = "wing"
datums = ["bottom", "back", "left"]
feature = [
  { name = "bottom", kind = "plane", origin = "0, 0, -500 mm", normal = [0, 0, -1] },
  { name = "back", kind = "plane", origin = "-500, 0, 0 mm", normal = [-1, 0, 0] },
  { name = "left", kind = "plane", origin = "0, -500, 0 mm", normal = [0, -1, 0] },
"#,
    );
    for (k, (x, y, z)) in pts.iter().enumerate() {
        t += &format!(
            "  {{ name = \"t{}\", kind = \"track\", origin = \"{x}, {y}, {z} mm\", direction = [1, 0, 0], normal = [0, 0, 1], width = \"30.27 mm\" }},\n",
            k + 1
        );
    }
    t += "]\ntolerance = [\n";
    for k in 0..pts.len() {
        t += &format!(
            "  {{ feature = \"t{}\", kind = \"profile\", value = \"0.4 mm\", datums = \"A\" }},\n",
            k + 1
        );
    }
    t += "]\n\n[[part]]\nname = \"panel\"\nfeature = [\n";
    for (k, (x, y, z)) in pts.iter().enumerate() {
        t += &format!(
            "  {{ name = \"r{}\", kind = \"roller\", origin = \"{x}, {y}, {z} mm\", axis = [0, 1, 0], diameter = \"30 mm\" }},\n",
            k + 1
        );
    }
    t += "]\n\n[[move]]\nkind = \"fixed\"\npart = \"wing\"\n\n[[move]]\nkind = \"best_fit\"\npart = \"panel\"\npairs = [";
    t += &(1..=pts.len())
        .map(|k| format!("[\"r{k}\", \"wing.t{k}\"]"))
        .collect::<Vec<_>>()
        .join(", ");
    t += "]\n\n[[measure]]\nname = \"mis\"\nkind = \"track_misalignment\"\ntracks = [";
    t += &(1..=pts.len())
        .map(|k| format!("\"wing.t{k}\""))
        .collect::<Vec<_>>()
        .join(", ");
    t += &format!(
        "]\nwhich = {which}\nstroke = \"400 mm\"\noutput = \"offset\"\n\n[[measure]]\nname = \"mis_angle\"\nkind = \"track_misalignment\"\ntracks = [{}]\nwhich = {which}\nstroke = \"400 mm\"\n",
        (1..=pts.len())
            .map(|k| format!("\"wing.t{k}\""))
            .collect::<Vec<_>>()
            .join(", ")
    );
    for k in 1..=pts.len() {
        t += &format!(
            "\n[[measure]]\nname = \"misfit{k}\"\nkind = \"distance\"\nfrom = \"panel.r{k}\"\nto = \"wing.t{k}\"\ndirection = [0, 0, 1]\n"
        );
    }
    t
}

fn parse(text: &str) -> Result<flapstack::input::AssemblyFile, String> {
    flapstack::input::parse(Path::new("tracks.toml"), text.to_string()).map_err(|e| e.to_string())
}

/// Offset of `p` from the reference of `others` (oriented with +z), by an SVD of the centred
/// points: the plane normal is the last right singular vector, the line direction the first.
fn reference_offset(others: &[Vector3<f64>], p: &Vector3<f64>, line: bool) -> f64 {
    let c = others.iter().sum::<Vector3<f64>>() / others.len() as f64;
    let a = DMatrix::from_fn(others.len(), 3, |i, j| others[i][j] - c[j]);
    let svd = a.svd(false, true);
    let v_t = svd.v_t.unwrap();
    let s = &svd.singular_values;
    let order: Vec<usize> = {
        let mut o: Vec<usize> = (0..s.len()).collect();
        o.sort_by(|&i, &j| s[j].total_cmp(&s[i]));
        o
    };
    let up = Vector3::z();
    if line {
        let u = Vector3::new(v_t[(order[0], 0)], v_t[(order[0], 1)], v_t[(order[0], 2)]);
        let m = (up - u * up.dot(&u)).normalize();
        m.dot(&(p - c))
    } else {
        // A 3 x 3 (or n x 3) matrix of planar points has a zero third singular value.
        let last = if s.len() == 3 { order[2] } else { 2 };
        let n = Vector3::new(v_t[(last, 0)], v_t[(last, 1)], v_t[(last, 2)]);
        let d = n.dot(&(p - c));
        if n.z < 0.0 { -d } else { d }
    }
}

/// The track features' indices and the profile input of each track.
fn track_inputs(asm: &Assembly, n: usize) -> Vec<usize> {
    (1..=n)
        .map(|k| {
            let f = asm
                .features
                .iter()
                .position(|x| x.name == format!("wing.t{k}"))
                .unwrap();
            asm.inputs
                .iter()
                .position(
                    |i| matches!(i.effect, Effect::Translate { feature, axis: 2 } if feature == f),
                )
                .unwrap_or_else(|| panic!("no z translation input for track {k}"))
        })
        .collect()
}

/// Sets track k's shift to `h[k]` (m), every other input at its nominal; evaluates one sample.
fn evaluate(asm: &Assembly, inputs: &[usize], h: &[f64]) -> Vec<f64> {
    let mut s = asm.scratch();
    for (k, i) in asm.inputs.iter().enumerate() {
        s.values[k] = i.nominal_value();
    }
    for (&k, &v) in inputs.iter().zip(h) {
        s.values[k] = v;
    }
    let mut out = vec![0.0; asm.measures.len()];
    asm.evaluate(&mut s, &mut out).unwrap();
    out
}

/// Evaluating samples (one at a time and four at once) allocates nothing once the scratch is
/// made: the fitted plane and line take static-size eigen decompositions, the line fit reuses
/// scratch sized for the plan's largest fit.
fn evaluation_does_not_allocate(asm: &Assembly) {
    let mut rng = ChaCha8Rng::seed_from_u64(9);
    let mut s = asm.scratch();
    let mut one = vec![0.0; asm.measures.len()];
    // The counter sees an allocation of this thread.
    let probe = allocations();
    std::hint::black_box(Vec::<u8>::with_capacity(16));
    assert_eq!(allocations(), probe + 1);
    let before = allocations();
    for _ in 0..20 {
        for lane in 0..4 {
            asm.draw(&mut rng, &mut s);
            asm.evaluate(&mut s, &mut one).unwrap();
            s.stash_lane(lane);
        }
        asm.evaluate4(&mut s).unwrap();
    }
    assert_eq!(allocations() - before, 0, "allocations while evaluating");
}

/// Lane i of four random samples equals the one-sample evaluation bit for bit.
fn lanes_equal_one_sample(asm: &Assembly) {
    let mut rng = ChaCha8Rng::seed_from_u64(5);
    let mut s = asm.scratch();
    let mut one = vec![0.0; asm.measures.len()];
    for _ in 0..50 {
        let mut rows = Vec::new();
        for lane in 0..4 {
            asm.draw(&mut rng, &mut s);
            rows.push(s.values.clone());
            s.stash_lane(lane);
        }
        asm.evaluate4(&mut s).unwrap();
        for (lane, row) in rows.iter().enumerate() {
            s.values.copy_from_slice(row);
            asm.evaluate(&mut s, &mut one).unwrap();
            for (k, x) in one.iter().enumerate() {
                assert_eq!(
                    x.to_bits(),
                    s.lane_output(k, lane).to_bits(),
                    "measure {}",
                    asm.measures[k].name
                );
            }
        }
    }
}

/// For a layout and a measured track: the reference is a line or a plane as expected, the
/// offset matches the SVD reference for several shift sets, the angle of a pure shift is zero,
/// and the lanes agree with the one-sample kernel.
fn check_layout(pts: &[(f64, f64, f64)], which: usize, line: bool, fit_line: bool) {
    let text = file(pts, which);
    let f = parse(&text).unwrap_or_else(|e| panic!("{e}"));
    let noted = f
        .warnings
        .iter()
        .any(|w| w.message.contains("lie on one line"));
    assert_eq!(noted, fit_line, "{:?}", f.warnings);
    let asm = f.assembly.unwrap();
    let inputs = track_inputs(&asm, pts.len());
    let mut rng = ChaCha8Rng::seed_from_u64(3);
    use rand::RngExt;
    for case in 0..20 {
        // The nominal first, then random shifts.
        let h: Vec<f64> = (0..pts.len())
            .map(|_| {
                if case == 0 {
                    0.0
                } else {
                    rng.random_range(-2e-4..2e-4)
                }
            })
            .collect();
        let out = evaluate(&asm, &inputs, &h);
        let at = |k: usize| Vector3::new(pts[k].0, pts[k].1, pts[k].2) * 1e-3 + Vector3::z() * h[k];
        let others: Vec<_> = (0..pts.len()).filter(|&k| k != which - 1).map(at).collect();
        let want = reference_offset(&others, &at(which - 1), line);
        assert!(
            (out[0] - want).abs() < 1e-15,
            "offset {:e} vs reference {want:e}",
            out[0]
        );
        // A shift along the normal does not turn the tracks: the angle over the stroke is 0.
        assert!(out[1].abs() < 1e-14, "angle {:e}", out[1]);
        if fit_line {
            // Points on a line: the middle roller of three is the centroid, so it lands on the
            // targets' centroid; the misfit is h_k - mean(h).
            let mean = h.iter().sum::<f64>() / h.len() as f64;
            if pts.len() == 3 {
                assert!(
                    (out[3] - (h[1] - mean)).abs() < 1e-15,
                    "misfit {:e}",
                    out[3]
                );
            }
        }
    }
    lanes_equal_one_sample(&asm);
    evaluation_does_not_allocate(&asm);
}

#[test]
fn three_tracks_on_one_line_measure_against_the_line_of_the_other_two() {
    // The three-track flap: rollers at y = 0.3, 1.5, 2.7 m on one spanwise line.
    let pts = [
        (450.0, 300.0, -120.0),
        (450.0, 1500.0, -120.0),
        (450.0, 2700.0, -120.0),
    ];
    for which in 1..=3 {
        check_layout(&pts, which, true, true);
    }
}

#[test]
fn three_tracks_off_a_line_measure_against_the_line_of_the_other_two() {
    // Two others are always a line; the panel's rollers span a plane, so the fit is the full
    // six degrees of freedom.
    let pts = [
        (0.0, 200.0, 80.0),
        (0.0, 1800.0, 80.0),
        (500.0, 1000.0, 80.0),
    ];
    check_layout(&pts, 3, true, false);
}

#[test]
fn four_and_more_tracks_use_the_plane_or_the_fitted_plane() {
    // The shipped flap's layout: the plane through three others.
    let flap = [
        (0.0, 200.0, 80.0),
        (0.0, 1800.0, 80.0),
        (500.0, 1740.0, 80.0),
        (500.0, 260.0, 80.0),
    ];
    check_layout(&flap, 4, false, false);
    // Six tracks (three per side of a 3 m flap), the fourth measured: the best-fit plane of
    // five, some not in the z = 80 mm plane.
    let six = [
        (0.0, 200.0, 80.0),
        (0.0, 1500.0, 95.0),
        (0.0, 2800.0, 80.0),
        (600.0, 2700.0, 60.0),
        (600.0, 1500.0, 70.0),
        (600.0, 300.0, 60.0),
    ];
    for which in [1, 4, 6] {
        check_layout(&six, which, false, false);
    }
}

#[test]
fn four_tracks_on_one_line_use_the_fitted_line() {
    let pts = [
        (450.0, 300.0, -120.0),
        (450.0, 1100.0, -120.0),
        (450.0, 1900.0, -120.0),
        (450.0, 2700.0, -120.0),
    ];
    check_layout(&pts, 2, true, true);
}

#[test]
fn bad_track_lists_are_errors_at_their_line() {
    let pts = [
        (0.0, 200.0, 80.0),
        (0.0, 1800.0, 80.0),
        (500.0, 1000.0, 80.0),
    ];
    let good = file(&pts, 2);
    let line_of =
        |text: &str, needle: &str| text.lines().position(|l| l.contains(needle)).unwrap() + 1;
    // Two tracks.
    let two = good.replace(
        "tracks = [\"wing.t1\", \"wing.t2\", \"wing.t3\"]\nwhich = 2\nstroke = \"400 mm\"\noutput",
        "tracks = [\"wing.t1\", \"wing.t2\"]\nwhich = 2\nstroke = \"400 mm\"\noutput",
    );
    assert_ne!(two, good);
    let e = parse(&two).unwrap_err();
    let l = line_of(&two, "tracks = [\"wing.t1\", \"wing.t2\"]");
    assert!(e.contains(&format!("tracks.toml:{l}:")), "{e}");
    assert!(
        e.contains("at least 3 tracks") && e.contains("found 2"),
        "{e}"
    );
    // `which` beyond the list: the valid positions are named.
    let four = good.replacen("which = 2", "which = 4", 1);
    let e = parse(&four).unwrap_err();
    assert!(
        e.contains(&format!("tracks.toml:{}:", line_of(&four, "which = 4"))),
        "{e}"
    );
    assert!(
        e.contains("unknown track 4") && e.contains("3 = wing.t3"),
        "{e}"
    );
    // A track listed twice.
    let twice = good.replacen(
        "\"wing.t1\", \"wing.t2\", \"wing.t3\"]\nwhich",
        "\"wing.t1\", \"wing.t2\", \"wing.t1\"]\nwhich",
        1,
    );
    let e = parse(&twice).unwrap_err();
    assert!(e.contains("listed twice"), "{e}");
    // A track normal along the reference line: nothing across it to measure.
    let line = [
        (450.0, 300.0, -120.0),
        (450.0, 1500.0, -120.0),
        (450.0, 2700.0, -120.0),
    ];
    let along = file(&line, 2).replace("normal = [0, 0, 1], width", "normal = [0, 1, 0], width");
    let e = parse(&along).unwrap_err();
    assert!(e.contains("lies along the reference line"), "{e}");
}

#[test]
fn best_fit_points_that_coincide_are_still_refused() {
    let pts = [
        (450.0, 300.0, -120.0),
        (450.0, 300.0, -120.0),
        (450.0, 300.0, -120.0),
    ];
    let text = file(&pts, 2);
    let e = parse(&text).unwrap_err();
    assert!(e.contains("best-fit points coincide"), "{e}");
}

#[test]
fn the_shipped_flap_evaluation_does_not_allocate() {
    let p = Path::new(env!("CARGO_MANIFEST_DIR")).join("assemblies/fowler_flap.toml");
    let asm = flapstack::input::load(&p)
        .unwrap_or_else(|e| panic!("{e}"))
        .assembly
        .unwrap();
    evaluation_does_not_allocate(&asm);
}
