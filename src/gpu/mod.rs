//! GPU access (placeholder until the GPU module lands).
