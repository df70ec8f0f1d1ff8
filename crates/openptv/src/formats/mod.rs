//! Reading and writing the files of a liboptv / PyPTV experiment folder.
//!
//! All I/O of the library lives here; algorithms never touch the filesystem.

pub mod atomic;
pub mod calblock;
pub mod experiment;
pub mod export;
pub mod fast_table;
pub mod fixed;
pub mod image;
pub mod ori;
pub mod par;
pub mod parameter_set;
pub mod postprocess;
pub mod pyptv_par;
pub mod results;
pub mod targets;
pub mod tiff_fast;
pub mod tokens;
pub mod truth;
pub mod yaml;

pub use atomic::{backup_path, write_atomic, write_atomic_with_backup};
