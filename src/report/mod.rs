//! Reports: pure renderers from result data to bytes (CSV, JSON, SVG, HTML), and `fs`, the one
//! module that writes files (atomically).

pub mod allocate;
pub mod csv;
pub mod fs;
pub mod html;
pub mod summary;
pub mod sweep;
pub mod trade;
