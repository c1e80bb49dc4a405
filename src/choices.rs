//! Named choices: an enum whose variants are spelled in files and on the command line, defined
//! once with its names. [`choices!`] gives the enum `ALL` (every variant, in order), `NAMES`
//! (their spellings, the list the reader's messages and the JSON Schema give), `name` and
//! `from_name`; a variant added to the enum is in every list.

/// Defines an enum of named choices:
///
/// ```ignore
/// choices! {
///     /// Doc.
///     #[derive(Debug, Clone, Copy, PartialEq, Eq)]
///     pub enum Colour {
///         /// Doc.
///         Red = "red",
///         Green = "green",
///     }
/// }
/// ```
macro_rules! choices {
    (
        $(#[$meta:meta])*
        $vis:vis enum $name:ident {
            $($(#[$vmeta:meta])* $variant:ident = $text:literal),+ $(,)?
        }
    ) => {
        $(#[$meta])*
        $vis enum $name {
            $($(#[$vmeta])* $variant),+
        }

        impl $name {
            /// Every choice, in the order of [`Self::NAMES`].
            pub const ALL: &'static [$name] = &[$($name::$variant),+];
            /// The spelling of every choice.
            pub const NAMES: &'static [&'static str] = &[$($text),+];

            /// The spelling of this choice.
            pub const fn name(self) -> &'static str {
                match self {
                    $($name::$variant => $text),+
                }
            }

            /// The choice spelled `s`, if any.
            pub fn from_name(s: &str) -> Option<$name> {
                match s {
                    $($text => Some($name::$variant),)+
                    _ => None,
                }
            }
        }
    };
}

pub(crate) use choices;
