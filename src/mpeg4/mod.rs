//! The MPEG-4 Face and Body Animation standard alone: the FAP and BAP tables,
//! FAPU, frames with masks, and the .fap/.bap text files. Every other stage
//! speaks in these types; this module depends on nothing else in animatron.
