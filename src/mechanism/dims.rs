//! Sizes of a mechanism and the small fixed-capacity vectors that carry per-roller and
//! per-actuator values through the per-sample path without allocating.
//!
//! A mechanism has `N` rollers (one per track) and `M` actuators, both read from the file
//! (`1..=MAX_ROLLERS`, `1..=MAX_ACTUATORS`). Per-roller and per-actuator values live in a
//! [`Fixed`] vector: an inline array of the largest size with its length, so a sample's inputs
//! and results are `Copy` and never touch the heap. It reads as a slice of its length
//! (`Deref<Target = [f64]>`) and serialises as a plain JSON array of that length.

/// The largest number of rollers (tracks) a mechanism may have.
pub const MAX_ROLLERS: usize = 8;
/// The largest number of actuators a mechanism may have.
pub const MAX_ACTUATORS: usize = 4;

/// Up to `C` values with a length; reads as a slice of that length.
#[derive(Clone, Copy)]
pub struct Fixed<const C: usize> {
    len: usize,
    v: [f64; C],
}

/// One value per roller.
pub type PerRoller = Fixed<MAX_ROLLERS>;
/// One value per actuator.
pub type PerActuator = Fixed<MAX_ACTUATORS>;

impl<const C: usize> Fixed<C> {
    /// `len` zeros. Panics if `len > C` (sizes are validated when the mechanism is read).
    #[inline]
    pub fn zeros(len: usize) -> Self {
        Self::filled(len, 0.0)
    }

    /// `len` copies of `x`. Panics if `len > C`.
    #[inline]
    pub fn filled(len: usize, x: f64) -> Self {
        assert!(len <= C, "{len} values exceed the capacity of {C}");
        let mut v = [0.0; C];
        v[..len].fill(x);
        Fixed { len, v }
    }

    /// A copy of `s`. Panics if `s.len() > C`.
    #[inline]
    pub fn from_slice(s: &[f64]) -> Self {
        let mut out = Self::zeros(s.len());
        out.v[..s.len()].copy_from_slice(s);
        out
    }

    /// `f` of every value.
    #[inline]
    pub fn map(mut self, f: impl Fn(f64) -> f64) -> Self {
        for x in self.as_mut_slice() {
            *x = f(*x);
        }
        self
    }

    /// The values.
    #[inline]
    pub fn as_slice(&self) -> &[f64] {
        &self.v[..self.len]
    }

    /// The values, mutable.
    #[inline]
    pub fn as_mut_slice(&mut self) -> &mut [f64] {
        &mut self.v[..self.len]
    }

    /// The first `K` values as an array (`K <= C`; entries past the length read as stored).
    #[inline(always)]
    pub(crate) fn head<const K: usize>(&self) -> [f64; K] {
        std::array::from_fn(|i| self.v[i])
    }
}

impl<const C: usize> std::ops::Deref for Fixed<C> {
    type Target = [f64];
    #[inline]
    fn deref(&self) -> &[f64] {
        self.as_slice()
    }
}

impl<const C: usize> std::ops::DerefMut for Fixed<C> {
    #[inline]
    fn deref_mut(&mut self) -> &mut [f64] {
        self.as_mut_slice()
    }
}

/// Indexing reads the inline array, so a constant index compiles without a bounds check; an
/// index past the length is a logic error caught in debug builds.
impl<const C: usize> std::ops::Index<usize> for Fixed<C> {
    type Output = f64;
    #[inline(always)]
    fn index(&self, i: usize) -> &f64 {
        debug_assert!(i < self.len, "index {i} past length {}", self.len);
        &self.v[i]
    }
}

impl<const C: usize> std::ops::IndexMut<usize> for Fixed<C> {
    #[inline(always)]
    fn index_mut(&mut self, i: usize) -> &mut f64 {
        debug_assert!(i < self.len, "index {i} past length {}", self.len);
        &mut self.v[i]
    }
}

impl<const C: usize> PartialEq for Fixed<C> {
    fn eq(&self, other: &Self) -> bool {
        self.as_slice() == other.as_slice()
    }
}

impl<const C: usize> std::fmt::Debug for Fixed<C> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        self.as_slice().fmt(f)
    }
}

impl<const C: usize> serde::Serialize for Fixed<C> {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        self.as_slice().serialize(s)
    }
}

impl<'de, const C: usize> serde::Deserialize<'de> for Fixed<C> {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        let v = Vec::<f64>::deserialize(d)?;
        if v.len() > C {
            return Err(serde::de::Error::custom(format!(
                "{} values, at most {C} allowed",
                v.len()
            )));
        }
        Ok(Self::from_slice(&v))
    }
}

impl<const C: usize, const K: usize> From<[f64; K]> for Fixed<C> {
    fn from(a: [f64; K]) -> Self {
        Self::from_slice(&a)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn reads_and_serialises_as_a_slice_of_its_length() {
        let mut r = PerRoller::from([1.0, 2.0, 3.0]);
        assert_eq!(r.len(), 3);
        r[1] = 5.0;
        assert_eq!(&*r, &[1.0, 5.0, 3.0]);
        assert_eq!(serde_json::to_string(&r).unwrap(), "[1.0,5.0,3.0]");
        let back: PerRoller = serde_json::from_str("[1.0,5.0,3.0]").unwrap();
        assert_eq!(back, r);
        assert!(serde_json::from_str::<PerActuator>("[1,2,3,4,5]").is_err());
        assert_ne!(PerRoller::zeros(2), PerRoller::zeros(3));
    }
}
