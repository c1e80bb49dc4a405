//! Reports: pure renderers from result data to bytes or text (CSV, JSON, SVG, HTML, the
//! terminal summary), and `fs`, the one module that writes files (atomically).

/// `writeln!` into a `String` (writing into a `String` cannot fail); the terminal renderers'.
macro_rules! outln {
    ($o:expr) => {
        $o.push('\n')
    };
    ($o:expr, $($t:tt)*) => {{
        use std::fmt::Write as _;
        let _ = writeln!($o, $($t)*);
    }};
}

pub mod allocate;
pub mod csv;
pub mod fs;
pub mod html;
pub mod samples;
pub mod summary;
pub mod sweep;
pub mod terminal;
pub mod trade;
