//! Scalar fields for SANS: what the robots sense.
//!
//! A [`Field`] is either a sum of analytic terms (the thesis's composite field is built
//! of mounds and ridges, thesis Fig. 40) plus an offset, or a grid read from a CSV or a
//! grayscale PNG (bilinear inside, the nearest edge value outside). Every field gives
//! its value and gradient at a point, its global maximum and minimum over its domain,
//! and its contour lines at a level.
//!
//! ```
//! use sans_field::Field;
//! let field = Field::load("../../fields/single_source.toml".as_ref()).unwrap();
//! let max = field.global_max();
//! assert!((max.at[0] - 215.0).abs() < 1e-6 && (max.at[1] - 150.0).abs() < 1e-6);
//! ```

mod contour;
mod error;
mod expr;
mod extrema;
pub mod features;
mod field;
mod grid;
mod load;
pub mod plume;
mod terms;

/// Uniform numbers in `[0, 1)` from `SplitMix64` of `seed`, for the unit tests' random
/// cases: the same cases on every machine.
#[cfg(test)]
pub(crate) fn test_uniforms(seed: u64) -> impl FnMut() -> f64 {
    let mut state = seed;
    move || {
        state = state.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = state;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^= z >> 31;
        (z >> 11) as f64 / (1u64 << 53) as f64
    }
}

pub use contour::{Contours, Polyline, nearest_projection};
pub use error::FieldError;
pub use expr::{EXPR_FUNCTIONS, EXPR_GRADIENT_STEP_M, Expr};
pub use extrema::{Critical, CriticalKind, Extremum, track_extremum};
pub use field::{Domain, Field, FieldKind, MAX_MOMENTS, Moment};
pub use grid::Grid;
pub use load::{MAX_ABS_VALUE, MAX_COORDINATE_M, MAX_FRAMES, MAX_PATH_POINTS, within};
pub use plume::{Current, Plume, PlumeSpec};
pub use terms::{Change, Crest, Envelope, Motion, Ridge, Strength, Term};
