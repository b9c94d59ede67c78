//! The micro-geometry of a woven cell.
//!
//! A validated `weave.toml` -> its cell ([`resolve`]: presets, matrices and drafts to the
//! interlacing matrix and the yarn of every thread) -> periodic yarn centre lines with crimp -> tubes triangulated after the
//! paper (a polygon in the bisector plane at each control point) with smooth normals, the
//! `(u, v)` surface parametrisation and its constant-time inverse, and local frames
//! (ALGORITHM.md sections 1-5).
//!
//! ```
//! use glam::Vec2;
//! use cloth_formats::weave::Segment;
//! use yarn_geometry::{Cell, ResolvedWeave, YarnShape};
//!
//! let yarn = YarnShape { radius: 0.2, sides: 8, segment: Segment::PerCrossing(8) };
//! let plain = ResolvedWeave::uniform(vec![vec![1, 0], vec![0, 1]], 1.0, yarn);
//! let cell = Cell::build(&plain)?;
//! assert_eq!(cell.period, Vec2::new(2.0, 2.0));
//! assert_eq!(cell.yarns.len(), 4);
//!
//! // Surface coordinates -> triangle and barycentrics -> point, frame and back.
//! let tube = &cell.yarns[0].tube;
//! let uv = Vec2::new(0.3, 0.7 * tube.y_length());
//! let point = tube.uv_to_point(uv);
//! assert!((point.uv - uv).length() < 1e-5);
//! assert!(point.frame.z.dot(point.frame.x.cross(point.frame.y)) > 0.999);
//! # Ok::<(), yarn_geometry::GeometryError>(())
//! ```

mod cell;
mod centerline;
pub mod drawdown;
mod error;
mod frame;
mod keyed;
mod neighbourhood;
mod obj;
mod tube;
mod uv;
mod weave;

pub use cell::{Cell, CellSize, MAX_SEGMENTS, MAX_SIDES, Yarn, YarnDir, YarnLength, YarnShape};
pub use error::GeometryError;
pub use frame::Frame;
pub use keyed::{Context, Kept, KeyedPlan, MAX_CONTEXT_CROSSINGS};
pub use neighbourhood::Neighbourhoods;
pub use tube::Tube;
pub use uv::SurfacePoint;
pub use weave::{ResolvedWeave, resolve};
