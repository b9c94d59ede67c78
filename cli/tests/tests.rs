//! Integration tests of this crate.
mod bake;
mod brdf_reference;
mod damaged;
mod draft;
mod export_obj;
mod help;
mod hostile;
mod inspect;
mod manners;
mod render;
mod render_reference;
mod shard;
