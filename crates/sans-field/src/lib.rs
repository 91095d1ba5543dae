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

pub use contour::{Contours, Polyline, nearest_projection};
pub use error::FieldError;
pub use expr::{EXPR_FUNCTIONS, EXPR_GRADIENT_STEP_M, Expr};
pub use extrema::{Critical, CriticalKind, Extremum, track_extremum};
pub use field::{Domain, Field, FieldKind, MAX_MOMENTS, Moment};
pub use grid::Grid;
pub use load::{MAX_ABS_VALUE, MAX_COORDINATE_M, MAX_FRAMES, MAX_PATH_POINTS, within};
pub use plume::{Current, Plume, PlumeSpec};
pub use terms::{Change, Crest, Envelope, Motion, Ridge, Strength, Term};
