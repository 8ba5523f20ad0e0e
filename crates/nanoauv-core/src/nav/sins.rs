//! SINS-based UKF (under construction).
