//! Readers of the lab's files (the contract is `docs/formats.md`): height maps
//! (X3P, ASCII), traction-tester logs, low-speed friction logs, stack-compression logs and
//! the web/roller catalogs. Every reader returns a typed record or an [`IngestError`]
//! naming the file, the line or archive entry, and the field. Readers never modify inputs.

pub mod budget;
pub mod error;
pub mod heightmap;
pub mod logs;
pub mod text;

pub use budget::{MemoryBudget, Reservation};
pub use error::{ErrorKind, IngestError};
pub use heightmap::{
    read_ascii, read_ascii_with, read_x3p, read_x3p_from, read_x3p_with, HeightMap,
};
pub use logs::{
    read_compression, read_friction, read_rollers, read_traction, read_webs, CompressionLog,
    FrictionLog, RollerEntry, TractionLog, WebEntry,
};
