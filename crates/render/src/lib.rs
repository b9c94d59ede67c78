//! The renderer: scenes of OBJ meshes covered with baked cloth, lit by sun and sky.
//!
//! Camera, lights, the cloth material (lookups into memory-mapped `.ctab` tables), the
//! integrator, the brute-force reference integrator and the film (PNG and EXR).
