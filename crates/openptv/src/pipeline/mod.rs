//! Pipeline steps on an experiment folder: read the legacy files once, run the in-memory
//! algorithms, write the results atomically.

pub mod track;
