//! (being built by the ESKF helper)
