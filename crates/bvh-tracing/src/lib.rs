//! Ray tracing for the bake and the renderer.
//!
//! A triangle BVH (closest hit, occlusion), tracing in the exact infinite
//! periodic tiling of a weave cell, and the length a segment runs inside yarns.
//!
//! ```
//! use bvh_tracing::{PeriodicTracer, synthetic};
//! use glam::{Vec2, Vec3};
//!
//! let tube = synthetic::TubeParams { radius: 0.2, sides: 12, segments: 8 };
//! let cell = synthetic::two_flat(2, 2, Vec2::new(1.0, 1.0), 0.25, tube);
//! let tracer = PeriodicTracer::new(cell).unwrap();
//! // Straight down onto the first warp yarn (x = 0.25): it is hit from outside.
//! let hit = tracer.trace(Vec3::new(0.25, 0.3, 1.0), Vec3::NEG_Z, 0.0).unwrap();
//! assert!(hit.front && hit.yarn == 0);
//! // The vertical chord through it, and through the weft below, is about 2 radii each.
//! let l = tracer.inside_lengths(Vec3::new(0.25, 0.25, 1.0), Vec3::NEG_Z, f32::INFINITY);
//! assert_eq!(l.len(), 2);
//! assert!(l.iter().all(|&(_, len)| (len - 0.4).abs() < 0.02));
//! ```

#[cfg(test)]
mod block;
mod brute;
mod bvh;
mod cell;
mod error;
mod grid;
mod hit;
mod inside;
mod mesh;
mod packet;
mod periodic;
mod simd;
pub mod synthetic;
mod tree;
mod triangle;
#[cfg(target_arch = "x86_64")]
mod wide;

pub use brute::{BruteForce, BruteHit};
pub use bvh::Bvh;
pub use error::TraceError;
pub use hit::{Hit, Ray, spawn_origin};
pub use mesh::CellMesh;
pub use periodic::{DEFAULT_MAX_CELLS, PacketTest, PeriodicHit, PeriodicTracer};
