//! The particle state shared by every engine and observer (placeholder).
