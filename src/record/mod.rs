//! MCAP recording and reading.
