//! Pipeline stages over an [`Experiment`](crate::formats::experiment::Experiment): each
//! stage reads its inputs through [`formats`](crate::formats), runs the algorithms (in
//! parallel where they allow it) and returns its results; writing them is the caller's job.

pub mod calibrate;
pub mod dense;
pub mod detect;
pub mod export;
pub mod lock;
pub mod postprocess;
pub mod run;
pub mod sequence;
pub mod track;
pub mod write;
