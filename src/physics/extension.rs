//! The catalogue of model extensions by name: one identifier per physical effect that the
//! 1999 model leaves out (model notes, "Extensions"), with its kebab-case spelling in
//! pipeline files, the command line, tables and reports.
//!
//! [`Extension::ALL`] is the one list that the `[diagnose] candidates` check, the CLI
//! help, the designed datasets of `synth` and the diagnosis's catalogue read.

use std::fmt;
use std::str::FromStr;

/// A physical effect the baseline model leaves out.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub enum Extension {
    /// Tension varies around the wrap (capstan law with air support): the film is set by
    /// the entry tension, not the midwrap one.
    EntryTension,
    /// μ0 depends on the normal load: μ = μref (T/Tref)^(n−1).
    FrictionLoad,
    /// Air escapes sideways over a finite web width.
    SideLeakage,
    /// Darcy through-flow of a porous web.
    Permeability,
    /// Air viscosity and mean free path from the logged temperature and pressure.
    AirTemperature,
    /// The Greenwood–Tripp asperity law in place of the parabolic one.
    ContactGt,
    /// Web inertia in the belt-wrap balance and the capstan relation.
    Inertia,
}

impl Extension {
    /// Every extension, in report order.
    pub const ALL: [Extension; 7] = [
        Extension::EntryTension,
        Extension::FrictionLoad,
        Extension::SideLeakage,
        Extension::Permeability,
        Extension::AirTemperature,
        Extension::ContactGt,
        Extension::Inertia,
    ];

    /// The kebab-case identifier.
    pub const fn id(self) -> &'static str {
        match self {
            Extension::EntryTension => "entry-tension",
            Extension::FrictionLoad => "friction-load",
            Extension::SideLeakage => "side-leakage",
            Extension::Permeability => "permeability",
            Extension::AirTemperature => "air-temperature",
            Extension::ContactGt => "contact-gt",
            Extension::Inertia => "inertia",
        }
    }

    /// Every identifier, comma-separated (help and error texts).
    pub fn list() -> String {
        Extension::ALL.map(Extension::id).join(", ")
    }
}

impl fmt::Display for Extension {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.id())
    }
}

/// An identifier that names no extension.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("unknown extension `{0}` (catalogue: {list})", list = Extension::list())]
pub struct UnknownExtension(pub String);

impl FromStr for Extension {
    type Err = UnknownExtension;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        Extension::ALL
            .into_iter()
            .find(|e| e.id() == s)
            .ok_or_else(|| UnknownExtension(s.to_string()))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ids_round_trip() {
        for e in Extension::ALL {
            assert_eq!(e.id().parse::<Extension>(), Ok(e));
            assert_eq!(e.to_string(), e.id());
        }
        let err = "side_leakage".parse::<Extension>().unwrap_err();
        assert!(
            err.to_string().contains("entry-tension, friction-load"),
            "{err}"
        );
    }
}
