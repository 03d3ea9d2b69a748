//! The stages' per-object work: the sketch stage (`sketch`, `rdsr-npr run`), the
//! render stage (`render`, `rdsr-render run`), the manifest and the contact sheets.

pub mod manifest;
pub mod preview;
pub mod render;
pub mod sketch;
