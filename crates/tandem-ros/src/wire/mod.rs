//! The rmw_zenoh wire format: CDR payloads, type hashes, key expressions, attachments and
//! liveliness tokens.

pub mod cdr;
pub mod msg;
pub mod rmw;
pub mod typehash;

#[cfg(test)]
mod tests;
