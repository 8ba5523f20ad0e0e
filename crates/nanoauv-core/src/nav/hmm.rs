//! HMM-based UKF (placeholder, written by helper "hmm").
