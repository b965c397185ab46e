//! Triangle meshes (being written).
