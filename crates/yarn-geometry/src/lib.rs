//! The micro-geometry of a woven cell.
//!
//! Weave matrix -> periodic yarn centre lines with crimp -> tubes triangulated after the
//! paper (a polygon in the bisector plane at each control point) with smooth normals, the
//! `(u, v)` surface parametrisation and its constant-time inverse, and local frames.
