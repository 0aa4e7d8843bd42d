//! The navigation tasks: episodes read from their own formats (R2R, REVERIE, and VLN-CE's
//! R2R-CE and RxR-CE in [`vlnce`]), predictions in
//! the leaderboard format, and the official metrics that score predictions against episodes.
//!
//! Everything here is about what an agent is asked and how its answer is judged, never about
//! how it moves: [`episode`] holds the tasks and their episodes, [`predictions`] the
//! trajectories an agent returns, [`metrics`] what the official evaluators compute from both.
//! The readers share `record`, typed access to the fields of one JSON record with errors
//! that name the file, the record and the field.

pub mod episode;
pub mod metrics;
pub mod predictions;
pub(crate) mod record;
pub mod vlnce;
