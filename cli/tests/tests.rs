//! Integration tests of this crate.
mod draft;
mod export_obj;
mod inspect;
