//! The recorder node (see below).
