//! Mahony AHRS (placeholder, written by helper "hmm").
