//! Preprocessing stages (zeroing, causal Butterworth low-pass).
