//! Ray tracing for the bake and the renderer.
//!
//! A triangle BVH over obvhs (closest hit, occlusion), tracing in the exact infinite
//! periodic tiling of a weave cell, and the length a segment runs inside yarns.
