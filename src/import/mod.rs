//! Importers of problem sets from elsewhere into this crate's scenario files, one importer per
//! file: each reads another tool's problem format, checks it loudly (errors name the source
//! entry and the field), and writes scenario TOML files ([`crate::scenario`]) and an index.
//!
//! | source | module |
//! | --- | --- |
//! | MotionBenchMaker's problem archive (`problems.tar.bz2`: MoveIt planning scenes and motion-plan requests) | [`mbm`] |

pub mod mbm;
