//! Sphere envelopes (being written).
