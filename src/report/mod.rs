//! Reports: pure renderers from result data to bytes or text (CSV, JSON, SVG, HTML, the
//! terminal summary), and `fs`, the one module that writes files (atomically).

pub mod allocate;
pub mod csv;
pub mod fs;
pub mod html;
pub mod samples;
pub mod summary;
pub mod sweep;
pub mod terminal;
pub mod trade;
