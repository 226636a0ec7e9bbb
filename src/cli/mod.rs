//! Command-line shells around the model: `simulate`, `analyze`, `plot`, `replay`.
